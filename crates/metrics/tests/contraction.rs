//! The audit on fields known to contract and known not to.

use fields::{
    FieldError, IntegrateConfig, LinearSystem, OdeSolver, Rk4ThreeEighths, Vector, VectorField,
};
use metrics::contraction::*;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// `ẋ = −α x`: contracting at rate α everywhere.
fn contracting(alpha: f64) -> LinearSystem<2> {
    LinearSystem::new(Matrix2::identity() * -alpha, Vector2::zeros()).unwrap()
}

/// Stable (eigenvalues −1, −1) but with a strong shear: distances grow before they shrink, and
/// the symmetric part has a positive eigenvalue `−1 + 5 = 4`.
struct Shear;
impl VectorField<2> for Shear {
    fn velocity(&self, x: &Vector<2>) -> Result<Vector<2>, FieldError> {
        Ok(Matrix2::new(-1.0, 10.0, 0.0, -1.0) * x)
    }
}

#[test]
fn a_contracting_linear_field_passes_the_audit() {
    let f = contracting(0.7);
    let pts = grid(&Vector2::new(-2.0, -1.0), &Vector2::new(2.0, 1.0), 21);
    assert_eq!(pts.len(), 441);
    let s = eigen_stats(&f, pts).unwrap();
    assert!((s.max + 0.7).abs() < 1e-12 && (s.mean + 0.7).abs() < 1e-12);
    assert_eq!(s.fraction_non_negative, 0.0);
    let cfg = IntegrateConfig {
        dt: 0.01,
        max_steps: 500,
        stop_speed: None,
    };
    let a = Rk4ThreeEighths
        .integrate(&f, &Vector2::new(1.0, 1.0), &cfg)
        .unwrap()
        .trajectory;
    let b = Rk4ThreeEighths
        .integrate(&f, &Vector2::new(1.01, 1.0), &cfg)
        .unwrap()
        .trajectory;
    let p = pair_convergence(&a, &b).unwrap();
    assert!((p.rate - 0.7).abs() < 1e-6, "rate {}", p.rate);
    assert!(p.max_growth <= 1.0);
}

#[test]
fn a_sheared_stable_field_fails_the_audit() {
    let pts = grid(&Vector2::new(-1.0, -1.0), &Vector2::new(1.0, 1.0), 5);
    let s = eigen_stats(&Shear, pts).unwrap();
    assert!((s.max - 4.0).abs() < 1e-6, "max {}", s.max);
    assert_eq!(s.fraction_non_negative, 1.0);
    let cfg = IntegrateConfig {
        dt: 0.01,
        max_steps: 300,
        stop_speed: None,
    };
    let a = Rk4ThreeEighths
        .integrate(&Shear, &Vector2::new(0.0, 1.0), &cfg)
        .unwrap()
        .trajectory;
    let b = Rk4ThreeEighths
        .integrate(&Shear, &Vector2::new(0.0, 1.01), &cfg)
        .unwrap()
        .trajectory;
    let p = pair_convergence(&a, &b).unwrap();
    // The offset in y feeds x through the shear: the pair first separates ~ 10 t e^{-t}.
    assert!(p.max_growth > 3.0, "growth {}", p.max_growth);
}

#[test]
fn eigenvalues_in_three_dimensions_and_degenerate_pairs() {
    let j = Matrix3::new(-1.0, 2.0, 0.0, 0.0, -3.0, 0.0, 0.0, 0.0, 0.5);
    // Symmetric part [[-1,1,0],[1,-3,0],[0,0,0.5]]: eigenvalues -2 ± √2 and 0.5.
    assert!((max_symmetric_eigenvalue::<3>(&j) - 0.5).abs() < 1e-12);
    let j2 = Matrix2::new(-1.0, 3.0, 1.0, -2.0);
    let e = max_symmetric_eigenvalue::<2>(&j2);
    let dense = ((j2 + j2.transpose()) * 0.5).symmetric_eigenvalues().max();
    assert!((e - dense).abs() < 1e-12);
    let cfg = IntegrateConfig {
        dt: 0.1,
        max_steps: 3,
        stop_speed: None,
    };
    let f = contracting(1.0);
    let a = Rk4ThreeEighths
        .integrate(&f, &Vector2::new(1.0, 0.0), &cfg)
        .unwrap()
        .trajectory;
    assert!(pair_convergence(&a, &a).is_err());
    assert!(eigen_stats(&f, Vec::<Vector2<f64>>::new()).is_err());
    assert_eq!(
        grid(&Vector3::zeros(), &Vector3::new(1.0, 1.0, 1.0), 3).len(),
        27
    );
}

#[test]
fn generalised_eigenvalue_sees_contraction_in_a_non_identity_metric() {
    use metrics::contraction::generalised_max_eigenvalue;
    // ẋ = A x with A = Θ⁻¹ (−I) Θ contracts at rate 1 in ΘᵀΘ, though the symmetric part of A
    // has a positive eigenvalue: the identity-metric audit flags it, the metric one does not.
    let theta = nalgebra::Matrix2::new(1.0, 4.0, 0.0, 1.0);
    let a = theta.try_inverse().unwrap() * -nalgebra::Matrix2::identity() * theta
        + theta.try_inverse().unwrap() * nalgebra::Matrix2::new(0.0, 3.0, -3.0, 0.0) * theta;
    assert!(metrics::contraction::max_symmetric_eigenvalue(&a) > 0.0);
    let mu = generalised_max_eigenvalue(&theta, &nalgebra::Matrix2::zeros(), &a).unwrap();
    assert!((mu + 1.0).abs() < 1e-12, "{mu}");
    // A varying factor: Θ(x) = diag(e^{x₀}, 1) along v contributes Θ̇ = diag(v₀ e^{x₀}, 0).
    let theta = nalgebra::Matrix2::new(2.0, 0.0, 0.0, 1.0);
    let theta_dot = nalgebra::Matrix2::new(0.5, 0.0, 0.0, 0.0);
    let df = -nalgebra::Matrix2::identity();
    let mu = generalised_max_eigenvalue(&theta, &theta_dot, &df).unwrap();
    assert!((mu - (0.25 - 1.0)).abs() < 1e-12, "{mu}");
    assert!(generalised_max_eigenvalue(&nalgebra::Matrix2::zeros(), &theta_dot, &df).is_none());
}
