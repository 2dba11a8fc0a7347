//! The pullback and modulation adapters: conjugacy of rollouts, analytic values, failures.

use fields::{
    Diffeomorphism, FieldError, IntegrateConfig, LinearSystem, Matrix, Modulated, Modulation,
    OdeSolver, Pullback, Rk4, Vector, VectorField,
};
use nalgebra::{Matrix2, Vector2};

/// `ψ(y) = (y₀, y₁ + ½ sin y₀)`: a global nonlinear diffeomorphism of the plane.
struct Shear;
impl Diffeomorphism<2> for Shear {
    fn forward(&self, y: &Vector<2>) -> Result<Vector<2>, FieldError> {
        Ok(Vector2::new(y.x, y.y + 0.5 * y.x.sin()))
    }
    fn inverse(&self, x: &Vector<2>) -> Result<Vector<2>, FieldError> {
        Ok(Vector2::new(x.x, x.y - 0.5 * x.x.sin()))
    }
    fn jacobian(&self, y: &Vector<2>) -> Result<Matrix<2>, FieldError> {
        Ok(Matrix2::new(1.0, 0.0, 0.5 * y.x.cos(), 1.0))
    }
}

/// `ψ(y) = (y₀³, y₁)`: a homeomorphism whose Jacobian is singular on `y₀ = 0`.
struct Cube;
impl Diffeomorphism<2> for Cube {
    fn forward(&self, y: &Vector<2>) -> Result<Vector<2>, FieldError> {
        Ok(Vector2::new(y.x.powi(3), y.y))
    }
    fn inverse(&self, x: &Vector<2>) -> Result<Vector<2>, FieldError> {
        Ok(Vector2::new(x.x.cbrt(), x.y))
    }
    fn jacobian(&self, y: &Vector<2>) -> Result<Matrix<2>, FieldError> {
        Ok(Matrix2::new(3.0 * y.x * y.x, 0.0, 0.0, 1.0))
    }
}

fn base() -> LinearSystem<2> {
    LinearSystem::new(Matrix2::new(-1.0, 0.5, -0.5, -2.0), Vector2::new(0.2, 0.1)).unwrap()
}

#[test]
fn pullback_rollouts_map_onto_base_rollouts() {
    let pull = Pullback {
        base: base(),
        map: Shear,
    };
    let config = IntegrateConfig {
        dt: 0.005,
        max_steps: 600,
        stop_speed: None,
    };
    let y0 = Vector2::new(1.5, -0.8);
    let ys = Rk4.integrate(&pull, &y0, &config).unwrap().trajectory;
    let xs = Rk4
        .integrate(&base(), &Shear.forward(&y0).unwrap(), &config)
        .unwrap()
        .trajectory;
    for i in (0..=600).step_by(50) {
        let y = ys.states().vector::<2>(i).unwrap();
        let x = xs.states().vector::<2>(i).unwrap();
        assert!((Shear.forward(&y).unwrap() - x).norm() < 1e-9, "step {i}");
        assert!((Shear.inverse(&x).unwrap() - y).norm() < 1e-9);
    }
    // The pullback's equilibrium is ψ⁻¹ of the base attractor.
    let eq = Shear.inverse(&Vector2::new(0.2, 0.1)).unwrap();
    assert!(pull.velocity(&eq).unwrap().norm() < 1e-15);
}

#[test]
fn pullback_reports_singular_jacobians_and_bad_input() {
    let pull = Pullback {
        base: base(),
        map: Cube,
    };
    assert!(matches!(
        pull.velocity(&Vector2::new(0.0, 1.0)),
        Err(FieldError::Singular { .. })
    ));
    let y = Vector2::new(0.7, 1.0);
    let expected = Vector2::new(
        base().velocity(&Cube.forward(&y).unwrap()).unwrap().x / (3.0 * 0.49),
        base().velocity(&Cube.forward(&y).unwrap()).unwrap().y,
    );
    assert!((pull.velocity(&y).unwrap() - expected).norm() < 1e-12);
    assert_eq!(
        pull.velocity(&Vector2::new(f64::NAN, 0.0)),
        Err(FieldError::NonFiniteInput)
    );
}

/// Rotates the base velocity by a fixed angle and scales it.
struct Turn(f64, f64);
impl Modulation<2> for Turn {
    fn modulate(&self, _x: &Vector<2>, v: &Vector<2>) -> Result<Vector<2>, FieldError> {
        Ok((nalgebra::Rotation2::new(self.0) * v) * self.1)
    }
}

#[test]
fn modulated_field_applies_the_modulation_to_the_base_velocity() {
    let m = Modulated {
        base: base(),
        modulation: Turn(0.3, 2.0),
    };
    let x = Vector2::new(-1.0, 0.4);
    let (fc, fm) = m.velocities(&x).unwrap();
    assert_eq!(fc, base().velocity(&x).unwrap());
    assert!((fm.norm() - 2.0 * fc.norm()).abs() < 1e-12);
    assert!((fc.angle(&fm) - 0.3).abs() < 1e-12);
    assert_eq!(m.velocity(&x).unwrap(), fm);
    // The finite-difference Jacobian of the composition is 2·R(0.3)·A.
    let j = m.jacobian(&x).unwrap();
    let exact: Matrix<2> = nalgebra::Rotation2::new(0.3).matrix() * base().matrix() * 2.0;
    assert!((j - exact).norm() < 1e-7);
}
