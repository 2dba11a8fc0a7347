use fields::{
    Circle, ConfigDistanceField, FieldError, IntegrateConfig, LinearSystem, Matrix, OdeSolver,
    PointRobot, Rk4ThreeEighths, VectorField, fd,
};
use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;

use crate::{
    Barrier, Change, CompactSupport, DistanceJet, FlowSolver, Friction, InverseBarrier, Product,
    SdfFlow, Swept, Transformed,
};

const SOLVERS: [FlowSolver; 3] = [
    FlowSolver::Convex,
    FlowSolver::Euler { steps: 10 },
    FlowSolver::Rk4 { steps: 10 },
];

fn circle() -> PointRobot<Circle> {
    PointRobot(Circle::new(Vector2::zeros(), 0.5).unwrap())
}

fn flow(solver: FlowSolver) -> SdfFlow<2, PointRobot<Circle>, InverseBarrier> {
    SdfFlow::new(circle(), InverseBarrier::default(), solver)
}

fn skill() -> LinearSystem<2> {
    LinearSystem::new(-Matrix2::identity(), Vector2::new(2.0, 0.3)).unwrap()
}

fn jet(q: &Vector2<f64>) -> DistanceJet<2> {
    let (value, gradient, hessian) = circle().distance_grad_hess_q(q);
    DistanceJet {
        value,
        gradient,
        hessian,
    }
}

/// Points at least `min` beyond the barrier (distance ≥ t_save + min, radius up to 2.5).
fn outside(min: f64) -> impl Strategy<Value = Vector2<f64>> {
    (0.6 + min..2.5f64, 0.0..std::f64::consts::TAU)
        .prop_map(|(r, a)| r * Vector2::new(a.cos(), a.sin()))
}

proptest! {
    #[test]
    fn barrier_gradients_match_finite_differences(q in outside(0.05)) {
        let inv = InverseBarrier::default();
        let cs = CompactSupport { inner: inv, start: 0.3, end: 0.8 };
        let bars: [&dyn Barrier<2>; 2] = [&inv, &cs];
        for b in bars {
            let (_, g) = b.eval(&q, &jet(&q)).unwrap().unwrap();
            let g_fd = fd::gradient(|p| b.eval(p, &jet(p)).unwrap().unwrap().0, &q, 1e-6);
            prop_assert!((g - g_fd).norm() < 1e-6 * (1.0 + g.norm()), "{g} vs {g_fd}");
        }
    }

    #[test]
    fn generator_jacobian_matches_finite_differences(q in outside(0.05)) {
        let f = flow(FlowSolver::Convex);
        let g = f.generator(&q, 0.0).unwrap();
        let j_fd = fd::jacobian(|p| f.generator(p, 0.0).unwrap().velocity, &q, 1e-6);
        prop_assert!((g.jacobian - j_fd).norm() < 1e-5 * (1.0 + g.jacobian.norm()));
    }

    #[test]
    fn flow_jacobians_match_finite_differences_for_every_solver(q in outside(0.5)) {
        for solver in SOLVERS {
            let f = flow(solver);
            let r = f.flow(&q).unwrap();
            let j_fd = fd::jacobian(|p| f.flow(p).unwrap().point, &q, 1e-6);
            prop_assert!((r.jacobian - j_fd).norm() < 1e-5 * (1.0 + r.jacobian.norm()), "{solver:?}");
        }
    }

    #[test]
    fn the_inverse_undoes_the_map_for_every_solver(q in outside(0.5)) {
        for solver in SOLVERS {
            let f = flow(solver);
            let x = f.flow(&q).unwrap().point;
            let back = f.invert(&x).unwrap();
            prop_assert!((back - q).norm() < 1e-9, "{solver:?}: {q} -> {x} -> {back}");
        }
    }
}

#[test]
fn rk4_reaches_the_barrier_near_the_obstacle_while_the_convex_map_is_defined() {
    // Fact 1: with u = Γ − t_save, u u̇ = −s_grad; from u < √(2 s t) = 0.447 the exact flow hits
    // the barrier within the horizon.
    let q = Vector2::new(0.5 + 0.1 + 0.3, 0.0);
    let err = flow(FlowSolver::Rk4 { steps: 20 }).flow(&q).unwrap_err();
    assert!(matches!(err, FieldError::BarrierReached { .. }), "{err:?}");
    assert!(flow(FlowSolver::Convex).flow(&q).is_ok());
    // Far enough out it is defined: u = 0.6 > 0.447.
    assert!(
        flow(FlowSolver::Rk4 { steps: 20 })
            .flow(&Vector2::new(1.2, 0.0))
            .is_ok()
    );
}

#[test]
fn the_convex_map_is_radially_monotone_and_covers_the_plane_but_the_centre() {
    // Fact 2: r' = r − s/u is increasing in r, from −∞ at the barrier to ∞.
    let f = flow(FlowSolver::Convex);
    let mut last = f64::NEG_INFINITY;
    for k in 1..400 {
        let r = 0.6 + 1e-4 * (1.05f64).powi(k);
        let x = f.flow(&Vector2::new(r, 0.0)).unwrap().point;
        assert!(x.x > last && x.y.abs() < 1e-12);
        last = x.x;
        let expected = r - 0.1 / (r - 0.6);
        assert!((x.x - expected).abs() < 1e-9 * (1.0 + expected.abs()));
    }
}

#[test]
fn bad_states_are_typed_errors() {
    let f = flow(FlowSolver::Rk4 { steps: 5 });
    assert_eq!(
        f.flow(&Vector2::new(f64::NAN, 0.0)).unwrap_err(),
        FieldError::NonFiniteInput
    );
    assert!(matches!(
        f.flow(&Vector2::new(0.55, 0.0)).unwrap_err(),
        FieldError::InsideObstacle { .. }
    ));
    assert!(matches!(
        f.flow(&Vector2::new(0.2, 0.0)).unwrap_err(),
        FieldError::InsideObstacle { .. }
    ));
    assert_eq!(
        f.invert(&Vector2::new(f64::INFINITY, 0.0)).unwrap_err(),
        FieldError::NonFiniteInput
    );
    let sdc = Transformed {
        base: skill(),
        flow: f,
        variant: Change::Sdc,
        friction: None,
    };
    assert!(sdc.velocity(&Vector2::new(0.3, 0.1)).is_err());
}

#[test]
fn sdc_trajectories_are_the_inverse_images_of_base_trajectories() {
    // The pullback identity: if y(t) solves SDC then x(t) = ψ(y(t)) solves the base system.
    for solver in SOLVERS {
        let f = flow(solver);
        let sdc = Transformed {
            base: skill(),
            flow: f,
            variant: Change::Sdc,
            friction: None,
        };
        // The base path passes the obstacle at a distance (not through ψ's missing point).
        let y0 = Vector2::new(-1.5, 1.0);
        let cfg = IntegrateConfig {
            dt: 0.01,
            max_steps: 300,
            stop_speed: None,
        };
        let ys = Rk4ThreeEighths.integrate(&sdc, &y0, &cfg).unwrap();
        let x0 = f.flow(&y0).unwrap().point;
        let xs = Rk4ThreeEighths.integrate(&skill(), &x0, &cfg).unwrap();
        for (y, x) in ys
            .trajectory
            .states()
            .iter()
            .zip(xs.trajectory.states().iter())
        {
            let y = Vector2::new(y[0], y[1]);
            let image = f.flow(&y).unwrap().point;
            let e = (image - Vector2::new(x[0], x[1])).norm();
            // Both sides carry the RK4 integration error of dt = 0.01 (≈ 1e-7 here).
            assert!(e < 1e-6, "{solver:?}: {e} at {y}");
        }
    }
}

#[test]
fn sdc_contracts_at_the_base_rate_in_the_pulled_back_metric() {
    // Base rate 1 (f = −(x − g)): ‖ψ(y₁) − ψ(y₂)‖ shrinks like e^{−t} along SDC rollouts.
    let f = flow(FlowSolver::Convex);
    let sdc = Transformed {
        base: skill(),
        flow: f,
        variant: Change::Sdc,
        friction: None,
    };
    let cfg = IntegrateConfig {
        dt: 0.01,
        max_steps: 400,
        stop_speed: None,
    };
    let a = Rk4ThreeEighths
        .integrate(&sdc, &Vector2::new(-1.5, 0.2), &cfg)
        .unwrap();
    let b = Rk4ThreeEighths
        .integrate(&sdc, &Vector2::new(-1.45, 0.26), &cfg)
        .unwrap();
    let image = |s: &[f64]| f.flow(&Vector2::new(s[0], s[1])).unwrap().point;
    let d0 = (image(a.trajectory.states().get(0)) - image(b.trajectory.states().get(0))).norm();
    for k in (0..=400).step_by(50) {
        let t = k as f64 * 0.01;
        let d = (image(a.trajectory.states().get(k)) - image(b.trajectory.states().get(k))).norm();
        assert!(
            d <= d0 * (-t).exp() * (1.0 + 1e-4) + 1e-12,
            "t {t}: {d} vs {}",
            d0 * (-t).exp()
        );
    }
}

#[test]
fn the_plain_reactive_field_is_not_contractive_near_the_barrier() {
    // (23): q̇ = f_c(q) + V(q). Its Jacobian is −I + DV, whose radial eigenvalue at the circle is
    // −1 + s/u²: positive for u < √s ≈ 0.316.
    let f = flow(FlowSolver::Convex);
    let q = Vector2::new(0.5 + 0.1 + 0.2, 0.0);
    let g = f.generator(&q, 0.0).unwrap();
    let j: Matrix<2> = -Matrix2::identity() + g.jacobian;
    let sym = 0.5 * (j + j.transpose());
    let top = sym.symmetric_eigenvalues().max();
    assert!((top - (-1.0 + 0.1 / 0.04)).abs() < 1e-9, "{top}");
    assert!(top > 0.0);
}

#[test]
fn sddc_keeps_the_goal_sdc_moves_it_and_compact_support_restores_it() {
    let goal = Vector2::new(2.0, 0.3);
    let inv = InverseBarrier::default();
    let sddc = Transformed {
        base: skill(),
        flow: flow(FlowSolver::Convex),
        variant: Change::Sddc,
        friction: None,
    };
    assert!(sddc.velocity(&goal).unwrap().norm() < 1e-15);
    let sdc = Transformed {
        variant: Change::Sdc,
        ..sddc
    };
    let offset = sdc.velocity(&goal).unwrap().norm();
    assert!(
        offset > 1e-3,
        "SDC moves the equilibrium: |f| at the goal {offset}"
    );
    let fixed = sdc.flow.invert(&goal).unwrap();
    assert!(
        sdc.velocity(&fixed).unwrap().norm() < 1e-9,
        "the fixed point is ψ⁻¹(goal)"
    );
    let cs = SdfFlow::new(
        circle(),
        CompactSupport {
            inner: inv,
            start: 0.5,
            end: 1.2,
        },
        FlowSolver::Convex,
    );
    let sdc_cs = Transformed {
        base: skill(),
        flow: cs,
        variant: Change::Sdc,
        friction: None,
    };
    assert_eq!(sdc_cs.velocity(&goal).unwrap(), Vector2::zeros());
}

#[test]
fn friction_keeps_base_speed_far_away_and_stops_at_the_surface() {
    let fr = Friction { beta: 10.0 };
    assert_eq!(fr.factor(0.0), 0.0);
    assert!((fr.factor(0.1) - 0.75).abs() < 1e-12);
    assert!(fr.factor(100.0) > 0.9999);
    let base = Vector2::new(3.0, 4.0);
    let m = Vector2::new(0.0, 2.0);
    assert!((fr.apply(100.0, &base, &m).norm() - 5.0).abs() < 1e-3);
    assert_eq!(fr.apply(1.0, &base, &Vector2::zeros()), Vector2::zeros());
    let f = flow(FlowSolver::Convex);
    let with = Transformed {
        base: skill(),
        flow: f,
        variant: Change::Sddc,
        friction: Some(fr),
    };
    let q = Vector2::new(-0.75, 0.0);
    let v = with.velocity(&q).unwrap();
    assert!((v.norm() - fr.factor(0.25) * skill().velocity(&q).unwrap().norm()).abs() < 1e-12);
}

#[test]
fn modulated_rollouts_go_around_the_circle_and_converge() {
    // Fact 2's numbers: SDC and SDDC with the Convex map pass the R = 0.5 circle and converge.
    let skill = LinearSystem::new(-Matrix2::identity(), Vector2::new(2.0, 0.0)).unwrap();
    for variant in [Change::Sdc, Change::Sddc] {
        let m = Transformed {
            base: skill.clone(),
            flow: flow(FlowSolver::Convex),
            variant,
            friction: None,
        };
        let cfg = IntegrateConfig {
            dt: 0.005,
            max_steps: 6000,
            stop_speed: Some(1e-6),
        };
        let r = Rk4ThreeEighths
            .integrate(&m, &Vector2::new(-2.0, 0.2), &cfg)
            .unwrap();
        let min = r
            .trajectory
            .states()
            .iter()
            .map(|s| Vector2::new(s[0], s[1]).norm() - 0.5)
            .fold(f64::INFINITY, f64::min);
        let end = r.trajectory.states().get(r.trajectory.len() - 1).to_vec();
        println!("{variant:?}: min distance {min}, {:?}", r.stats);
        assert!(min > 0.1, "{variant:?}: min distance {min}");
        assert!(r.stats.converged, "{variant:?}: {:?} end {end:?}", r.stats);
    }
}

#[test]
fn the_convex_map_folds_in_a_shell_beyond_the_barrier() {
    // r' = r − s/(r − R − t) reaches 0 at r* = (0.6 + √(0.36 + 0.4)) / 2 ≈ 0.736: the tangential
    // stretch r'/r of J_ψ changes sign there, so the Convex map is a diffeomorphism only on
    // r > r* (docs/method.md §3, fact 2's "thin shell"); SDDC started on the symmetry axis drifts into
    // that shell and stalls at the barrier (measured: (−0.601, 0.0004) after 6000 steps).
    let f = flow(FlowSolver::Convex);
    let r_star = (0.6 + (0.36f64 + 0.4).sqrt()) / 2.0;
    let det = |r: f64| {
        f.flow(&Vector2::new(0.0, r))
            .unwrap()
            .jacobian
            .determinant()
    };
    assert!(det(r_star).abs() < 1e-9, "{}", det(r_star));
    assert!(det(r_star + 0.01) > 0.0 && det(r_star - 0.01) < 0.0);
    let sddc = Transformed {
        base: skill(),
        flow: f,
        variant: Change::Sddc,
        friction: None,
    };
    let cfg = IntegrateConfig {
        dt: 0.005,
        max_steps: 6000,
        stop_speed: Some(1e-6),
    };
    let axis = LinearSystem::new(-Matrix2::identity(), Vector2::new(2.0, 0.0)).unwrap();
    let sddc = Transformed { base: axis, ..sddc };
    let r = Rk4ThreeEighths
        .integrate(&sddc, &Vector2::new(-2.0, 0.01), &cfg)
        .unwrap();
    let end = r.trajectory.states().get(r.trajectory.len() - 1);
    let gamma = Vector2::new(end[0], end[1]).norm() - 0.5;
    assert!(!r.stats.converged && gamma < 0.11, "stalled at Γ = {gamma}");
}

mod controller {
    use super::*;
    use crate::{Controller, ControllerConfig, Flags};
    use fields::{DistanceField, DistanceFieldHessian, Matrix};

    fn controller(
        solver: FlowSolver,
        variant: Change,
    ) -> Controller<2, LinearSystem<2>, PointRobot<Circle>, InverseBarrier> {
        let field = Transformed {
            base: skill(),
            flow: flow(solver),
            variant,
            friction: None,
        };
        Controller {
            field,
            config: ControllerConfig::default(),
        }
    }

    /// [`controller`] (Convex, SDC, the barrier uncut) with `fallback`.
    pub(super) fn controller_with(
        fallback: crate::ApproachFallback,
    ) -> Controller<2, LinearSystem<2>, PointRobot<Circle>, InverseBarrier> {
        let mut c = controller(FlowSolver::Convex, Change::Sdc);
        c.config.fallback = fallback;
        c
    }

    fn finite(s: &crate::Step<2>) -> bool {
        s.next
            .iter()
            .chain(s.velocity.iter())
            .all(|v| v.is_finite())
            && s.gamma.is_finite()
    }

    #[test]
    fn inside_the_barrier_the_step_pushes_out_along_the_gradient() {
        let c = controller(FlowSolver::Convex, Change::Sdc);
        for q in [
            Vector2::new(0.55, 0.1),
            Vector2::new(0.2, -0.1),
            Vector2::new(0.0, 0.6),
        ] {
            let s = c.step(&q).unwrap();
            assert!(s.flags.contains(Flags::INSIDE_BARRIER) && finite(&s), "{q}");
            assert!(s.next.norm() > q.norm(), "moves outward from {q}");
            assert!((s.velocity.norm() - s.base_velocity.norm()).abs() < 1e-12);
        }
    }

    #[test]
    fn the_speed_limit_keeps_the_direction_and_flags_the_step() {
        let free = controller(FlowSolver::Convex, Change::Sdc);
        let q = Vector2::new(-0.7, 0.2);
        let s = free.step(&q).unwrap();
        let speed = s.velocity.norm();
        assert!(!s.flags.contains(Flags::SATURATED));
        let mut limited = controller(FlowSolver::Convex, Change::Sdc);
        limited.config.speed_limit = Some(0.5 * speed);
        let l = limited.step(&q).unwrap();
        assert!(l.flags.contains(Flags::SATURATED));
        assert!((l.velocity.norm() - 0.5 * speed).abs() < 1e-12);
        assert!((l.velocity - 0.5 * s.velocity).norm() < 1e-12);
        assert!((l.next - (q + limited.config.dt * l.velocity)).norm() < 1e-15);
        assert!(l.flags.names().any(|n| n == "saturated"));
        // Below the limit nothing changes.
        limited.config.speed_limit = Some(2.0 * speed);
        assert_eq!(limited.step(&q).unwrap(), s);
    }

    #[test]
    fn a_multi_step_flow_that_reaches_the_barrier_falls_back_to_the_convex_map() {
        let c = controller(FlowSolver::Rk4 { steps: 10 }, Change::Sddc);
        let q = Vector2::new(-0.85, 0.05);
        let s = c.step(&q).unwrap();
        assert!(s.flags.contains(Flags::FLOW_REACHED_BARRIER) && finite(&s));
        let convex = controller(FlowSolver::Convex, Change::Sddc)
            .step(&q)
            .unwrap();
        assert_eq!(s.velocity, convex.velocity);
        let far = c.step(&Vector2::new(-1.8, 0.05)).unwrap();
        assert!(
            far.flags.is_empty() && far.flow_evaluations == 40,
            "{:?}",
            far.flags
        );
    }

    #[test]
    fn where_the_convex_map_folds_or_nearly_does_the_step_keeps_the_skill_minus_its_approach() {
        // Circle R = 0.5: the Convex map folds for 0.6 < r < r* ≈ 0.736 (det J_ψ < 0).
        let r_star = (0.6 + (0.36f64 + 0.4).sqrt()) / 2.0;
        for variant in [Change::Sdc, Change::Sddc] {
            let c = controller(FlowSolver::Convex, variant);
            for (r, folded) in [(0.65, true), (0.7, true), (r_star + 1e-5, false)] {
                for a in [0.3f64, 1.9, 3.5] {
                    let q = r * Vector2::new(a.cos(), a.sin());
                    let s = c.step(&q).unwrap();
                    assert!(
                        finite(&s) && s.flags.contains(Flags::ILL_CONDITIONED),
                        "{q}"
                    );
                    assert_eq!(s.flags.contains(Flags::FOLDED), folded, "{q}");
                    if !folded {
                        assert!(s.condition > 1e3, "{}", s.condition);
                    }
                    let base = skill().velocity(&q).unwrap();
                    let n = q / r;
                    let expected = base - base.dot(&n).min(0.0) * n;
                    assert!((s.velocity - expected).norm() < 1e-12, "{q}");
                    assert!(s.velocity.dot(&n) >= -1e-15 && s.velocity.norm() <= base.norm());
                }
            }
            // Well outside the shell the modulated velocity is used, unflagged.
            let q = Vector2::new(-1.0, 0.4);
            let s = c.step(&q).unwrap();
            assert!(s.flags.is_empty() && s.condition < 1e3);
            assert_eq!(s.velocity, c.field.velocity(&q).unwrap());
        }
    }

    #[test]
    fn at_the_goal_the_state_is_held() {
        let c = controller(FlowSolver::Convex, Change::Sddc);
        let s = c.step(&Vector2::new(2.0, 0.3)).unwrap();
        assert!(s.flags.contains(Flags::AT_GOAL));
        assert_eq!(s.next, Vector2::new(2.0, 0.3));
        assert_eq!(s.flags.names().collect::<Vec<_>>(), ["at_goal"]);
    }

    /// Γ = 1 everywhere: a field whose gradient vanishes.
    #[derive(Clone, Copy)]
    struct Flat;
    impl DistanceField<2> for Flat {
        fn distance_and_gradient(&self, _: &Vector2<f64>) -> (f64, Vector2<f64>) {
            (1.0, Vector2::zeros())
        }
    }
    impl DistanceFieldHessian<2> for Flat {
        fn distance_gradient_hessian(&self, _: &Vector2<f64>) -> (f64, Vector2<f64>, Matrix<2>) {
            (1.0, Vector2::zeros(), Matrix::<2>::zeros())
        }
    }

    #[test]
    fn a_vanishing_gradient_is_flagged_and_leaves_the_skill_unchanged() {
        let flow = SdfFlow::new(
            PointRobot(Flat),
            InverseBarrier::default(),
            FlowSolver::Convex,
        );
        let field = Transformed {
            base: skill(),
            flow,
            variant: Change::Sdc,
            friction: None,
        };
        let c = Controller {
            field,
            config: ControllerConfig::default(),
        };
        let q = Vector2::new(0.3, 0.4);
        let s = c.step(&q).unwrap();
        assert!(s.flags.contains(Flags::ZERO_GRADIENT));
        assert_eq!(s.velocity, skill().velocity(&q).unwrap());
        assert!((s.condition - 1.0).abs() < 1e-12);
    }

    #[test]
    fn at_the_fold_the_step_is_flagged_and_finite() {
        let c = controller(FlowSolver::Convex, Change::Sdc);
        let r_star = (0.6 + (0.36f64 + 0.4).sqrt()) / 2.0;
        let s = c.step(&Vector2::new(-r_star, 0.0)).unwrap();
        assert!(
            s.flags.contains(Flags::ILL_CONDITIONED) && finite(&s),
            "{s:?}"
        );
        assert!(c.step(&Vector2::new(f64::NAN, 0.0)).is_err());
    }

    /// The test skill, counting its evaluations.
    struct Counting(std::cell::Cell<usize>);

    impl VectorField<2> for Counting {
        fn velocity(&self, q: &Vector2<f64>) -> Result<Vector2<f64>, FieldError> {
            self.0.set(self.0.get() + 1);
            skill().velocity(q)
        }
    }

    #[test]
    fn a_lean_sdc_step_evaluates_the_skill_once_and_moves_the_same() {
        for solver in SOLVERS {
            for friction in [None, Some(Friction { beta: 2.0 })] {
                let counting = Counting(std::cell::Cell::new(0));
                let field = Transformed {
                    base: &counting,
                    flow: flow(solver),
                    variant: Change::Sdc,
                    friction,
                };
                let full = Controller {
                    field,
                    config: ControllerConfig::default(),
                };
                let lean = Controller {
                    field,
                    config: ControllerConfig {
                        base_at_state: false,
                        ..ControllerConfig::default()
                    },
                };
                let q = Vector2::new(-1.2, 0.35);
                let a = full.step(&q).unwrap();
                let calls_full = counting.0.replace(0);
                let b = lean.step(&q).unwrap();
                let calls_lean = counting.0.replace(0);
                assert!(a.flags.is_empty() && b.flags.is_empty(), "{a:?} {b:?}");
                assert_eq!(a.velocity, b.velocity, "{solver:?}");
                assert_eq!(a.next, b.next);
                assert_eq!(a.base_velocity, skill().velocity(&q).unwrap());
                let image = field.flow.flow(&q).unwrap().point;
                // With friction the speed needs f_c(y): both evaluate it.
                if friction.is_some() {
                    assert_eq!((calls_full, calls_lean), (2, 2));
                    assert_eq!(b.base_velocity, a.base_velocity);
                } else {
                    assert_eq!((calls_full, calls_lean), (2, 1), "{solver:?}");
                    assert_eq!(b.base_velocity, skill().velocity(&image).unwrap());
                }
            }
        }
    }

    #[test]
    fn controlled_rollouts_stay_finite_and_outside_the_obstacle() {
        for solver in SOLVERS {
            for variant in [Change::Sdc, Change::Sddc] {
                let c = controller(solver, variant);
                for start in [
                    Vector2::new(-2.0, 0.2),
                    Vector2::new(-2.0, 0.0),
                    Vector2::new(-1.0, -1.0),
                ] {
                    let mut q = start;
                    for _ in 0..1500 {
                        let s = c.step(&q).unwrap();
                        assert!(finite(&s));
                        q = s.next;
                        assert!(
                            q.norm() > 0.5,
                            "{solver:?} {variant:?} from {start}: entered at {q}"
                        );
                    }
                }
            }
        }
    }
}

mod fallbacks;

/// `b_inv · b_swept` with the test skill (speed ‖q − goal‖, floor 0.5).
fn swept_barrier() -> Product<InverseBarrier, Swept<LinearSystem<2>>> {
    Product(
        InverseBarrier::default(),
        Swept {
            skill: skill(),
            speed_floor: 0.5,
        },
    )
}

proptest! {
    #[test]
    fn swept_barrier_gradients_match_finite_differences(q in outside(0.05)) {
        let goal = Vector2::new(2.0, 0.3);
        // Skip the goal's immediate neighbourhood, where the blend weight's FD stencil is stiff.
        prop_assume!((q - goal).norm() > 0.02);
        let sw = Swept { skill: skill(), speed_floor: 0.5 };
        let prod = swept_barrier();
        let bars: [&dyn Barrier<2>; 2] = [&sw, &prod];
        for b in bars {
            let (v, g) = b.eval(&q, &jet(&q)).unwrap().unwrap();
            prop_assert!(v.is_finite() && v >= 0.0);
            let g_fd = fd::gradient(|p| b.eval(p, &jet(p)).unwrap().unwrap().0, &q, 1e-7);
            prop_assert!((g - g_fd).norm() < 1e-5 * (1.0 + g.norm()), "{q}: {g} vs {g_fd}");
        }
    }

    #[test]
    fn flow_jacobians_with_the_swept_barrier_match_finite_differences(q in outside(0.5)) {
        prop_assume!((q - Vector2::new(2.0, 0.3)).norm() > 0.02);
        for solver in SOLVERS {
            let f = SdfFlow::new(circle(), swept_barrier(), solver);
            let r = f.flow(&q).unwrap();
            let j_fd = fd::jacobian(|p| f.flow(p).unwrap().point, &q, 1e-7);
            prop_assert!((r.jacobian - j_fd).norm() < 1e-5 * (1.0 + r.jacobian.norm()), "{solver:?}");
            let back = f.invert(&r.point).unwrap();
            prop_assert!((back - q).norm() < 1e-8, "{solver:?}: {q} -> {back}");
        }
    }
}

#[test]
fn the_swept_factor_is_one_heading_at_the_obstacle_zero_heading_away_and_one_at_rest() {
    let sw = Swept {
        skill: skill(),
        speed_floor: 0.5,
    };
    let factor = |q: Vector2<f64>| sw.eval(&q, &jet(&q)).unwrap().unwrap().0;
    // On the x axis left of the circle the skill (goal (2, 0.3)) heads almost straight at it.
    let at = Vector2::new(-1.5, 0.0);
    let c = skill()
        .velocity(&at)
        .unwrap()
        .normalize()
        .dot(&jet(&at).gradient);
    assert!((factor(at) - 0.5 * (1.0 - c)).abs() < 1e-12 && factor(at) > 0.99);
    // Right of the circle on the line to the goal it heads straight away: (2,0.3)-(1,0.15) ∥ q.
    let away = Vector2::new(1.0, 0.15);
    assert!(factor(away) < 1e-12, "{}", factor(away));
    // Tangential motion: half the barrier.
    // (goal − q)·q = 0 on the circle over the diameter 0–goal: x = 1, y² − 0.3 y − 1 = 0.
    let side = Vector2::new(1.0, 0.5 * (0.3 + (0.09f64 + 4.0).sqrt()));
    assert!((factor(side) - 0.5).abs() < 1e-12, "{}", factor(side));
    // At the goal the direction is undefined: the full barrier, finite, zero gradient.
    let goal = Vector2::new(2.0, 0.3);
    let (b, db) = sw.eval(&goal, &jet(&goal)).unwrap().unwrap();
    assert_eq!((b, db), (1.0, Vector2::zeros()));
    // Inside the blend zone it is between the raw factor and 1.
    // Near the goal (speed 0.1 = 0.2 floor): 1 − w + w·raw with the smoothstep w = 0.104.
    let near = goal + Vector2::new(0.0, 0.1);
    let raw = 0.5 * (1.0 - Vector2::new(0.0, -1.0).dot(&jet(&near).gradient));
    let w = 0.2 * 0.2 * (3.0 - 0.4);
    assert!((factor(near) - (1.0 - w + w * raw)).abs() < 1e-12);
    assert!(factor(near) > raw + 0.03 && factor(near) < 1.0);
    // The product is undefined exactly where the inverse barrier is.
    let inside = Vector2::new(0.55, 0.0);
    assert!(
        swept_barrier()
            .eval(&inside, &jet(&inside))
            .unwrap()
            .is_none()
    );
    assert_eq!(Barrier::<2>::safety_distance(&swept_barrier()), 0.1);
}

#[test]
fn motion_leaving_the_obstacle_is_left_alone_by_the_swept_barrier_only() {
    // At (1, 0.15) the skill heads straight away from the circle toward its goal.
    let y = Vector2::new(1.0, 0.15);
    let fc = skill().velocity(&y).unwrap();
    let sdc = |swept: bool| {
        if swept {
            Transformed {
                base: skill(),
                flow: SdfFlow::new(circle(), swept_barrier(), FlowSolver::Convex),
                variant: Change::Sdc,
                friction: None,
            }
            .velocity(&y)
            .unwrap()
        } else {
            Transformed {
                base: skill(),
                flow: flow(FlowSolver::Convex),
                variant: Change::Sdc,
                friction: None,
            }
            .velocity(&y)
            .unwrap()
        }
    };
    let plain = (sdc(false) - fc).norm() / fc.norm();
    let swept = (sdc(true) - fc).norm() / fc.norm();
    assert!(
        plain > 0.05,
        "inverse barrier alone changes the field: {plain}"
    );
    assert!(swept < 1e-3 * plain.max(1e-3), "swept: {swept} vs {plain}");
}

#[test]
fn a_failing_skill_surfaces_through_the_swept_barrier_as_an_error() {
    let sw = Swept {
        skill: skill(),
        speed_floor: 0.5,
    };
    let q = Vector2::new(f64::NAN, 0.0);
    let r = Barrier::<2>::eval(&sw, &q, &jet(&Vector2::new(1.0, 0.0)));
    assert!(matches!(r, Err(FieldError::NonFiniteInput)), "{r:?}");
}

proptest! {
    #[test]
    fn sdc_is_the_pullback_of_its_base_through_the_flow(
        x in -2.5..2.5f64, y in -2.5..2.5f64, rk4 in any::<bool>(),
    ) {
        let q = Vector2::new(x, y);
        let solver = if rk4 { FlowSolver::Rk4 { steps: 5 } } else { FlowSolver::Convex };
        let sdc = Transformed {
            base: skill(),
            flow: flow(solver),
            variant: Change::Sdc,
            friction: None,
        };
        let pullback = fields::Pullback { base: skill(), map: flow(solver) };
        match (sdc.velocity(&q), pullback.velocity(&q)) {
            // The same solve of the same system: the same bits.
            (Ok(a), Ok(b)) => prop_assert_eq!(a, b),
            (Err(a), Err(b)) => prop_assert_eq!(
                std::mem::discriminant(&a),
                std::mem::discriminant(&b)
            ),
            (a, b) => prop_assert!(false, "{a:?} vs {b:?}"),
        }
    }
}
