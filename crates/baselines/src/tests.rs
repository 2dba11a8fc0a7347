use diffeo_flow::{Barrier, Change, DistanceJet, FlowSolver, InverseBarrier, SdfFlow, Transformed};
use fields::{
    Circle, ConfigDistanceField, DistanceField, DistanceFieldHessian, FieldError, IntegrateConfig,
    LinearSystem, Matrix, Modulated, OdeSolver, PointRobot, Rk4, Vector, VectorField, fd,
};
use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;

use crate::{Arpf, MAX_OBSTACLES, ModulationMatrix, MultiModulation, NaturalGradientDt};

fn circle() -> PointRobot<Circle> {
    PointRobot(Circle::new(Vector2::zeros(), 0.5).unwrap())
}

fn skill() -> LinearSystem<2> {
    LinearSystem::new(-Matrix2::identity(), Vector2::new(2.0, 0.3)).unwrap()
}

/// The skill under a modulation, as a vector field.
fn bent<M>(modulation: M) -> Modulated<LinearSystem<2>, M> {
    Modulated {
        base: skill(),
        modulation,
    }
}

#[test]
fn the_modulation_matrix_has_the_analytic_eigenvalues() {
    // p = ρ = 1: Γ_M = (Γ + 1)², λ = 1 ∓ 1/Γ_M. At Γ = 1: 0.75 and 1.25.
    let m = ModulationMatrix::new(circle());
    let mm = bent(m);
    let (ln, lt) = m.eigenvalues(1.0);
    assert!((ln - 0.75).abs() < 1e-15 && (lt - 1.25).abs() < 1e-15);
    assert_eq!(m.eigenvalues(0.0), (0.0, 2.0));
    // At q = (−1.5, 0) (Γ = 1, normal (−1, 0)) the skill's velocity (3.5, 0.3) has normal part
    // (3.5, 0) (towards the obstacle: × 0.75) and tangent part (0, 0.3) (× 1.25).
    let v = mm.velocity(&Vector2::new(-1.5, 0.0)).unwrap();
    assert!(
        (v - Vector2::new(0.75 * 3.5, 1.25 * 0.3)).norm() < 1e-12,
        "{v}"
    );
    // Moving away: the normal part is kept (no tail effect). At (1.5, 0): f = (0.5, 0.3).
    let v = mm.velocity(&Vector2::new(1.5, 0.0)).unwrap();
    assert!((v - Vector2::new(0.5, 1.25 * 0.3)).norm() < 1e-12, "{v}");
    // A different power and reactivity: Γ_M = (Γ+1)^4, λ_n = 1 − Γ_M^{−1/2} = 1 − 1/(Γ+1)².
    let mm2 = ModulationMatrix {
        power: 2.0,
        reactivity: 2.0,
        ..m
    };
    assert!((mm2.eigenvalues(1.0).0 - 0.75).abs() < 1e-15);
    assert!(matches!(
        mm.velocity(&Vector2::new(0.2, 0.0)),
        Err(FieldError::InsideObstacle { .. })
    ));
}

#[test]
fn modulation_matrix_rollouts_never_enter_the_obstacle_from_100_starts() {
    let mm = bent(ModulationMatrix::new(circle()));
    let cfg = IntegrateConfig {
        dt: 0.01,
        max_steps: 1500,
        stop_speed: Some(1e-6),
    };
    for k in 0..100 {
        let a = std::f64::consts::TAU * k as f64 / 100.0;
        let r = 0.8 + 1.7 * ((k * 37) % 100) as f64 / 100.0;
        let start = r * Vector2::new(a.cos(), a.sin());
        let run = Rk4.integrate(&mm, &start, &cfg).unwrap();
        let dmin = run
            .trajectory
            .states()
            .iter()
            .map(|p| Vector2::new(p[0], p[1]).norm() - 0.5)
            .fold(f64::INFINITY, f64::min);
        assert!(dmin > 0.0, "start {start}: entered (D_min {dmin})");
    }
}

#[test]
fn a_vanishing_gradient_leaves_the_skill_unchanged() {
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
    let q = Vector2::new(0.3, 0.4);
    let mm = bent(ModulationMatrix::new(PointRobot(Flat)));
    assert_eq!(mm.velocity(&q).unwrap(), skill().velocity(&q).unwrap());
    let arpf = bent(Arpf::new(PointRobot(Flat)));
    assert_eq!(arpf.velocity(&q).unwrap(), skill().velocity(&q).unwrap());
}

proptest! {
    #[test]
    fn the_arpf_repulsion_is_minus_the_potential_gradient(
        r in 0.65..2.5f64, a in 0.0..std::f64::consts::TAU
    ) {
        let arpf = bent(Arpf { eta: 0.05, ..Arpf::new(circle()) });
        let q = r * Vector2::new(a.cos(), a.sin());
        let v_of = |p: &Vector<2>| arpf.modulation.potential(circle().distance_and_grad_q(p).0).0;
        let grad = fd::gradient(v_of, &q, 1e-7);
        let repulsion = arpf.velocity(&q).unwrap() - skill().velocity(&q).unwrap();
        prop_assert!((repulsion + grad).norm() < 1e-6 * (1.0 + grad.norm()), "{repulsion} vs {grad}");
    }
}

#[test]
fn arpf_is_undefined_inside_its_safety_distance() {
    let arpf = bent(Arpf::new(circle()));
    assert!(matches!(
        arpf.velocity(&Vector2::new(0.55, 0.0)),
        Err(FieldError::InsideObstacle { .. })
    ));
    // Zero potential (and force) at Γ − t_safe = 1.
    assert_eq!(arpf.modulation.potential(1.1), (0.0, 0.0));
}

/// A plane `Γ = x₁ + 2`; with the linear barrier `b = Γ` and horizon 2 the Convex map's
/// Jacobian is the reflection `J = I − 2 e₁e₁ᵀ` (orthogonal).
#[derive(Clone, Copy)]
struct Plane;
impl ConfigDistanceField<2> for Plane {
    fn distance_grad_hess_q(&self, q: &Vector<2>) -> (f64, Vector<2>, Matrix<2>) {
        (q.x + 2.0, Vector2::new(1.0, 0.0), Matrix::<2>::zeros())
    }
}
#[derive(Clone, Copy)]
struct Linear;
impl Barrier<2> for Linear {
    fn eval(
        &self,
        _q: &Vector<2>,
        d: &DistanceJet<2>,
    ) -> Result<Option<(f64, Vector<2>)>, FieldError> {
        Ok(Some((d.value, d.gradient)))
    }
    fn safety_distance(&self) -> f64 {
        f64::NEG_INFINITY
    }
}

#[test]
fn with_an_orthogonal_flow_jacobian_dt_as_printed_is_jacobian_times_sdc() {
    // V = −Γ e₁, DV = −e₁e₁ᵀ; horizon 2: J = I − 2 e₁e₁ᵀ, a reflection (J = Jᵀ = J⁻¹).
    let mut flow = SdfFlow::new(Plane, Linear, FlowSolver::Convex);
    flow.horizon = 2.0;
    let y = Vector2::new(0.4, -0.7);
    let j = flow.flow(&y).unwrap().jacobian;
    assert!((j.transpose() * j - Matrix2::identity()).norm() < 1e-15);
    let dt = NaturalGradientDt {
        base: skill(),
        map: flow,
    };
    let sdc = Transformed {
        base: skill(),
        flow,
        variant: Change::Sdc,
        friction: None,
    };
    let (v_dt, v_sdc) = (dt.velocity(&y).unwrap(), sdc.velocity(&y).unwrap());
    assert!((v_dt - j * v_sdc).norm() < 1e-12, "{v_dt} vs J·{v_sdc}");
    // ... so they differ wherever f_c(ψ(y)) has a normal component (here it does).
    assert!((v_dt - v_sdc).norm() > 0.1);
}

#[test]
fn dt_solves_the_natural_gradient_system_over_a_real_flow() {
    let flow = SdfFlow::new(
        circle(),
        InverseBarrier::default(),
        FlowSolver::Rk4 { steps: 10 },
    );
    let dt = NaturalGradientDt {
        base: skill(),
        map: flow,
    };
    let y = Vector2::new(-1.3, 0.4);
    let r = flow.flow(&y).unwrap();
    let v = dt.velocity(&y).unwrap();
    let residual = r.jacobian.transpose() * r.jacobian * v - skill().velocity(&r.point).unwrap();
    assert!(residual.norm() < 1e-12, "{residual}");
    assert!(matches!(
        dt.velocity(&Vector2::new(0.55, 0.0)),
        Err(FieldError::InsideObstacle { .. })
    ));
}

#[test]
fn arpf_breaks_contraction_next_to_a_curved_obstacle() {
    // J = J_c − V''nnᵀ − V'∇²Γ; for the circle ∇²Γ = (I − nnᵀ)/r and V' < 0 inside the
    // potential's reach, so the tangential eigenvalue of the symmetric part is −1 + |V'|/r,
    // positive once |V'| > r (docs/method.md §4: ARPF can violate contraction). The skill itself
    // contracts at rate 1 everywhere.
    let arpf = bent(Arpf::new(circle()));
    for (u, expect_positive) in [(0.01, true), (0.9, false)] {
        let r = 0.5 + 0.1 + u;
        let q = Vector2::new(0.0, r);
        let j = fd::jacobian(|p| arpf.velocity(p).unwrap(), &q, 1e-7);
        let sym = 0.5 * (j + j.transpose());
        let lmax = sym.symmetric_eigen().eigenvalues.max();
        let (_, dv) = arpf.modulation.potential(0.1 + u);
        let predicted = -1.0 + dv.abs() / r;
        assert!(
            (lmax - predicted).abs() < 1e-3 * (1.0 + predicted.abs()),
            "{lmax} vs {predicted}"
        );
        assert_eq!(lmax > 0.0, expect_positive, "u = {u}: λmax = {lmax}");
    }
}

fn second_circle() -> PointRobot<Circle> {
    PointRobot(Circle::new(Vector2::new(1.1, 0.9), 0.35).unwrap())
}

proptest! {
    #[test]
    fn with_one_obstacle_the_weighted_product_is_the_single_modulation(
        x in -2.5..2.5f64, y in -2.5..2.5f64,
    ) {
        let q = Vector2::new(x, y);
        prop_assume!(q.norm() > 0.51);
        let one = bent(ModulationMatrix::new(circle())).velocity(&q).unwrap();
        let multi = bent(MultiModulation::new(&[circle()])).velocity(&q).unwrap();
        prop_assert!((one - multi).norm() <= 1e-14 * (1.0 + one.norm()));
    }

    #[test]
    fn the_weights_pick_the_touched_obstacle_and_sum_to_one_for_two(
        a in 0.0..5.0f64, b in 0.0..5.0f64,
    ) {
        prop_assume!(a + b > 0.0);
        let mut w = [0.0; 2];
        MultiModulation::<()>::weights(&[a, b], &mut w);
        prop_assert!((w[0] - b / (a + b)).abs() < 1e-15 && (w[1] - a / (a + b)).abs() < 1e-15);
        prop_assert!((w[0] + w[1] - 1.0).abs() < 1e-15);
    }
}

#[test]
fn weights_of_three_obstacles() {
    let mut w = [0.0; 3];
    // On obstacle 1's surface: ω = (1, 0, 0) whatever the others.
    MultiModulation::<()>::weights(&[0.0, 0.7, 3.0], &mut w);
    assert_eq!(w, [1.0, 0.0, 0.0]);
    // By the formula: ω_1 = (2/(1+2))·(3/(1+3)) = 0.5.
    MultiModulation::<()>::weights(&[1.0, 2.0, 3.0], &mut w);
    assert!((w[0] - 0.5).abs() < 1e-15, "{w:?}");
    // Two surfaces touched at once: both count fully.
    MultiModulation::<()>::weights(&[0.0, 0.0, 1.0], &mut w);
    assert_eq!(w, [1.0, 1.0, 0.0]);
}

#[test]
fn multi_obstacle_rollouts_never_enter_either_circle_from_100_starts() {
    let both = [circle(), second_circle()];
    let mm = bent(MultiModulation::new(&both));
    let cfg = IntegrateConfig {
        dt: 0.01,
        max_steps: 1500,
        stop_speed: Some(1e-6),
    };
    let gap = |p: &Vector2<f64>| (p.norm() - 0.5).min((p - Vector2::new(1.1, 0.9)).norm() - 0.35);
    let mut near = 0;
    let mut runs = 0;
    for k in 0..130 {
        let a = std::f64::consts::TAU * k as f64 / 130.0;
        let r = 0.8 + 1.7 * ((k * 37) % 100) as f64 / 100.0;
        let start = r * Vector2::new(a.cos(), a.sin());
        if gap(&start) < 0.05 || runs == 100 {
            continue;
        }
        runs += 1;
        let run = Rk4.integrate(&mm, &start, &cfg).unwrap();
        let dmin = run
            .trajectory
            .states()
            .iter()
            .map(|p| gap(&Vector2::new(p[0], p[1])))
            .fold(f64::INFINITY, f64::min);
        assert!(dmin > 0.0, "start {start}: entered (D_min {dmin})");
        near += usize::from(dmin < 0.1);
    }
    assert_eq!(runs, 100);
    // The test is not vacuous: many rollouts pass close to a surface.
    assert!(near >= 10, "{near}");
}

#[test]
fn the_multi_obstacle_modulation_refuses_what_it_cannot_hold() {
    let q = Vector2::new(-1.0, -1.0);
    let too_many = [circle(); MAX_OBSTACLES + 1];
    let many = bent(MultiModulation::new(&too_many));
    assert!(matches!(
        many.velocity(&q),
        Err(FieldError::TooMany { found: 17, .. })
    ));
    let both = [circle(), second_circle()];
    let two = bent(MultiModulation::new(&both));
    assert!(matches!(
        two.velocity(&Vector2::new(1.1, 0.8)),
        Err(FieldError::InsideObstacle { .. })
    ));
    // Far from both: the skill, almost unchanged (both weights' factors are small).
    let far = Vector2::new(-40.0, 30.0);
    let (f, v) = (skill().velocity(&far).unwrap(), two.velocity(&far).unwrap());
    assert!((f - v).norm() < 1e-2 * f.norm());
}
