//! Fixed-step solvers: convergence order against an exact solution, contraction of rollouts,
//! stopping, counting and failure reporting.

use fields::{
    ContractiveSystem, Euler, FieldError, FixedStep, IntegrateConfig, IntegrationError,
    LinearSystem, OdeSolver, Rk4, Rk4ThreeEighths, Vector, VectorField,
};
use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;

/// `ẋ = (−a I + w J) x`: exact solution `e^{−at} R(wt) x0`.
fn spiral() -> LinearSystem<2> {
    LinearSystem::new(Matrix2::new(-0.5, -2.0, 2.0, -0.5), Vector2::zeros()).unwrap()
}

fn error_at_t2<S: OdeSolver>(solver: &S, dt: f64) -> f64 {
    let steps = (2.0 / dt).round() as usize;
    let config = IntegrateConfig {
        dt,
        max_steps: steps,
        stop_speed: None,
    };
    let r = solver
        .integrate(&spiral(), &Vector2::new(1.0, 0.0), &config)
        .unwrap();
    let last = r.trajectory.states().vector::<2>(steps).unwrap();
    let exact = (-0.5 * 2.0f64).exp() * Vector2::new((4.0f64).cos(), (4.0f64).sin());
    (last - exact).norm()
}

#[test]
fn solvers_have_their_convergence_order() {
    for (solver, order) in [
        (FixedStep::Euler, 1.0),
        (FixedStep::Rk4, 4.0),
        (FixedStep::Rk4ThreeEighths, 4.0),
    ] {
        let e1 = error_at_t2(&solver, 0.02);
        let e2 = error_at_t2(&solver, 0.01);
        let observed = (e1 / e2).log2();
        assert!(
            (observed - order).abs() < 0.25,
            "{}: observed order {observed} ({e1} -> {e2})",
            solver.name()
        );
    }
    // The two fourth-order rules are different methods with different error constants.
    assert_ne!(error_at_t2(&Rk4, 0.02), error_at_t2(&Rk4ThreeEighths, 0.02));
}

#[test]
fn rollout_records_states_velocities_and_counts() {
    let s = spiral();
    let config = IntegrateConfig {
        dt: 0.01,
        max_steps: 100_000,
        stop_speed: Some(1e-4),
    };
    let r = Rk4
        .integrate(&s, &Vector2::new(2.0, -1.0), &config)
        .unwrap();
    assert!(r.stats.converged);
    assert_eq!(r.trajectory.len(), r.stats.steps + 1);
    assert_eq!(r.stats.evaluations, r.stats.steps * 4 + 1);
    let v = r.trajectory.velocities().unwrap();
    let n = r.trajectory.len();
    assert!(Vector2::from_column_slice(v.get(n - 1)).norm() < 1e-4);
    assert!(Vector2::from_column_slice(v.get(n - 2)).norm() >= 1e-4);
    for i in [0, n / 2, n - 1] {
        let x = r.trajectory.states().vector::<2>(i).unwrap();
        assert_eq!(v.get(i), s.velocity(&x).unwrap().as_slice());
    }
    let euler = Euler
        .integrate(&s, &Vector2::new(2.0, -1.0), &config)
        .unwrap();
    assert_eq!(euler.stats.evaluations, euler.stats.steps + 1);
}

struct FailsBeyond(f64);
impl VectorField<2> for FailsBeyond {
    fn velocity(&self, x: &Vector<2>) -> Result<Vector<2>, FieldError> {
        if x.x > self.0 {
            Err(FieldError::InsideObstacle {
                distance: self.0 - x.x,
            })
        } else {
            Ok(Vector2::new(1.0, 0.0))
        }
    }
}

struct Explodes;
impl VectorField<2> for Explodes {
    fn velocity(&self, x: &Vector<2>) -> Result<Vector<2>, FieldError> {
        Ok(x * 1e300)
    }
}

#[test]
fn failures_are_reported_with_the_partial_rollout() {
    let config = IntegrateConfig {
        dt: 0.1,
        max_steps: 100,
        stop_speed: None,
    };
    match Rk4ThreeEighths.integrate(&FailsBeyond(0.55), &Vector2::zeros(), &config) {
        Err(IntegrationError::Field {
            step,
            source,
            partial,
            ..
        }) => {
            // States 0.0 … 0.5 are good; the step from 0.5 evaluates at 0.5 + 0.1/3·… > 0.55.
            assert_eq!(step, 5);
            assert_eq!(partial.len(), 6);
            assert!(matches!(source, FieldError::InsideObstacle { .. }));
        }
        other => panic!("expected a field failure, got {other:?}"),
    }
    match Euler.integrate(&Explodes, &Vector2::new(1.0, 1.0), &config) {
        Err(IntegrationError::Field {
            source, partial, ..
        }) => {
            assert!(matches!(source, FieldError::NonFiniteOutput { .. }));
            assert!(partial.states().first_non_finite().is_none());
        }
        other => panic!("expected a non-finite failure, got {other:?}"),
    }
    let bad = |dt, max_steps, stop_speed| IntegrateConfig {
        dt,
        max_steps,
        stop_speed,
    };
    for c in [
        bad(0.0, 10, None),
        bad(f64::NAN, 10, None),
        bad(0.1, 0, None),
        bad(0.1, 10, Some(-1.0)),
    ] {
        assert!(matches!(
            Rk4.integrate(&spiral(), &Vector2::zeros(), &c),
            Err(IntegrationError::InvalidConfig(_))
        ));
    }
    assert_eq!(
        Rk4.integrate(&spiral(), &Vector2::new(f64::NAN, 0.0), &config),
        Err(IntegrationError::NonFiniteStart)
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Two rollouts of a contractive system approach each other at least at the claimed rate.
    #[test]
    fn rollouts_of_a_contractive_system_contract(
        a in -3.0..-0.2f64, b in -2.0..2.0f64, c in -3.0..-0.2f64,
        x in -2.0..2.0f64, y in -2.0..2.0f64, dx in -0.5..0.5f64, dy in -0.5..0.5f64,
    ) {
        // Symmetric part diag(a, c) plus a skew part of size b: contractive at rate min(|a|, |c|).
        let s = LinearSystem::new(Matrix2::new(a, b, -b, c), Vector2::new(0.1, -0.3)).unwrap();
        let rate = s.claimed_rate().unwrap();
        prop_assert!((rate - a.abs().min(c.abs())).abs() < 1e-9);
        let config = IntegrateConfig { dt: 0.01, max_steps: 300, stop_speed: None };
        let x0 = Vector2::new(x, y);
        let r1 = Rk4ThreeEighths.integrate(&s, &x0, &config).unwrap();
        let r2 = Rk4ThreeEighths.integrate(&s, &(x0 + Vector2::new(dx, dy)), &config).unwrap();
        let d0 = (dx * dx + dy * dy).sqrt();
        for i in (0..=300).step_by(30) {
            let d = (r1.trajectory.states().vector::<2>(i).unwrap()
                - r2.trajectory.states().vector::<2>(i).unwrap()).norm();
            let t = r1.trajectory.times()[i];
            prop_assert!(d <= (-rate * t).exp() * d0 * (1.0 + 1e-6) + 1e-15);
        }
    }
}
