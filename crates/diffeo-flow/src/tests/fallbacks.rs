//! The ill-conditioned fallback: what it reuses of the proposal, and the tapered rule
//! (`ApproachFallback::Tapered`) against the removing one, with a barrier cut off between
//! Γ = 0.1 (its safety distance) and 0.4 around the circle. The condition limit 1 makes every
//! step inside the support fall back (`J_ψ` is the identity outside it, condition exactly 1),
//! so the fallback alone is what these tests measure.

use super::*;
use std::cell::Cell;

use crate::{ApproachFallback, Controller, ControllerConfig, Flags};

const START: f64 = 0.1;
const END: f64 = 0.4;

fn cut() -> CompactSupport<InverseBarrier> {
    CompactSupport {
        inner: InverseBarrier::default(),
        start: START,
        end: END,
    }
}

fn controller(
    goal: Vector2<f64>,
    fallback: ApproachFallback,
) -> Controller<2, LinearSystem<2>, PointRobot<Circle>, CompactSupport<InverseBarrier>> {
    Controller {
        field: Transformed {
            base: LinearSystem::new(-Matrix2::identity(), goal).unwrap(),
            flow: SdfFlow::new(circle(), cut(), FlowSolver::Convex),
            variant: Change::Sdc,
            friction: None,
        },
        config: ControllerConfig {
            condition_limit: 1.0,
            fallback,
            ..ControllerConfig::default()
        },
    }
}

#[test]
fn the_share_is_the_cutoff_and_products_multiply_it() {
    let inv = InverseBarrier::default();
    for g in [0.05, 0.1, 0.17, 0.25, 0.33, 0.4, 0.9] {
        assert_eq!(Barrier::<2>::active_share(&inv, g), 1.0);
        let chi = cut().cutoff(g).0;
        assert_eq!(Barrier::<2>::active_share(&cut(), g), chi);
        let both = Product(cut(), cut());
        assert_eq!(Barrier::<2>::active_share(&both, g), chi * chi);
        let with_swept = Product(
            cut(),
            Swept {
                skill: skill(),
                speed_floor: 0.5,
            },
        );
        assert_eq!(Barrier::<2>::active_share(&with_swept, g), chi);
    }
    assert_eq!(Barrier::<2>::active_share(&cut(), START), 1.0);
    assert_eq!(Barrier::<2>::active_share(&cut(), END), 0.0);
}

#[test]
fn inside_the_support_the_fallback_removes_the_barriers_share_of_the_approach() {
    let goal = Vector2::new(2.0, 0.3);
    let removed = controller(goal, ApproachFallback::Removed);
    let tapered = controller(goal, ApproachFallback::Tapered);
    for gamma in [0.12, 0.2, 0.25, 0.3, 0.38, 0.399] {
        for a in [0.4f64, 2.0, 3.3] {
            let n = Vector2::new(a.cos(), a.sin());
            let q = (0.5 + gamma) * n;
            let base = removed.field.base.velocity(&q).unwrap();
            let (r, t) = (removed.step(&q).unwrap(), tapered.step(&q).unwrap());
            assert!(r.flags.contains(Flags::ILL_CONDITIONED), "{q}");
            assert_eq!(r.flags, t.flags, "{q}");
            let approach = base.dot(&n).min(0.0);
            let chi = cut().cutoff(gamma).0;
            assert!((r.velocity - (base - approach * n)).norm() < 1e-12, "{q}");
            assert!(
                (t.velocity - (base - chi * approach * n)).norm() < 1e-12,
                "{q}"
            );
            // Away from the obstacle both keep the skill whole; toward it the tapered
            // step keeps the share 1 − χ of the approach.
            assert!(
                (t.velocity.dot(&n) - (1.0 - chi) * approach - base.dot(&n).max(0.0)).abs() < 1e-12
            );
        }
    }
    // Outside the support neither falls back, and both are the skill.
    let q = Vector2::new(-1.2, 0.1);
    let (r, t) = (removed.step(&q).unwrap(), tapered.step(&q).unwrap());
    assert!(r.flags.is_empty() && r == t);
    assert_eq!(t.velocity, removed.field.base.velocity(&q).unwrap());
}

#[test]
fn without_a_support_the_tapered_fallback_is_the_removing_one() {
    let mut c = super::controller::controller_with(ApproachFallback::Tapered);
    let removed = super::controller::controller_with(ApproachFallback::Removed);
    for q in [Vector2::new(0.65, 0.1), Vector2::new(-0.1, 0.7)] {
        let (a, b) = (c.step(&q).unwrap(), removed.step(&q).unwrap());
        assert!(a.flags.contains(Flags::ILL_CONDITIONED), "{q}");
        assert_eq!(a, b, "{q}");
    }
    c.config.fallback = ApproachFallback::Removed;
    assert_eq!(c.config, removed.config);
}

/// A goal inside the support straight in front of the obstacle: the removing fallback
/// stops the approach where the support begins, short of the goal; the tapered one
/// arrives, and stays beyond the support's start.
#[test]
fn a_goal_inside_the_support_is_reached_by_the_tapered_fallback_only() {
    let goal = Vector2::new(-0.75, 0.0);
    let run = |fallback| {
        let c = controller(goal, fallback);
        let mut q = Vector2::new(-2.0, 0.0);
        let mut least = f64::INFINITY;
        for _ in 0..3000 {
            let s = c.step(&q).unwrap();
            q = s.next;
            least = least.min(q.norm() - 0.5);
        }
        ((q - goal).norm(), least)
    };
    let (removed, _) = run(ApproachFallback::Removed);
    let (tapered, least) = run(ApproachFallback::Tapered);
    assert!(
        removed > 0.1,
        "the removing fallback stalls {removed} from the goal"
    );
    assert!(
        tapered < 1e-6,
        "the tapered fallback ends {tapered} from the goal"
    );
    assert!(least > 0.249, "closest Γ {least}");
}

proptest! {
    /// Wherever the goal is, behind the obstacle included, the tapered fallback's rollouts
    /// never come within the support's start (where the whole approach is removed): the
    /// approach it keeps vanishes there.
    #[test]
    fn tapered_rollouts_never_pass_the_supports_start(
        start in (0.5 + END + 0.01..2.5f64, 0.0..std::f64::consts::TAU),
        goal in (0.5 + START + 0.01..2.5f64, 0.0..std::f64::consts::TAU),
    ) {
        let at = |(r, a): (f64, f64)| r * Vector2::new(a.cos(), a.sin());
        let c = controller(at(goal), ApproachFallback::Tapered);
        let mut q = at(start);
        for _ in 0..600 {
            let s = c.step(&q).unwrap();
            prop_assert!(s.next.iter().all(|v| v.is_finite()));
            q = s.next;
            prop_assert!(q.norm() - 0.5 > START, "entered the support's start at {}", q);
        }
    }
}

/// The circle's distance, counting its evaluations.
struct Counted<'a>(PointRobot<Circle>, &'a Cell<usize>);

impl ConfigDistanceField<2> for Counted<'_> {
    fn distance_grad_hess_q(&self, q: &Vector2<f64>) -> (f64, Vector2<f64>, Matrix<2>) {
        self.1.set(self.1.get() + 1);
        self.0.distance_grad_hess_q(q)
    }
}

/// An ill-conditioned step takes the skill and the distance from its proposal when the
/// proposal holds them at the state: one search of the obstacles a step, not two, and the
/// same step to the bit. SDC without the base at the state still evaluates them again.
#[test]
fn the_fallback_reuses_the_proposals_distance_and_skill() {
    let calls = Cell::new(0);
    let goal = Vector2::new(2.0, 0.3);
    let counted = |variant, base_at_state| Controller {
        field: Transformed {
            base: LinearSystem::new(-Matrix2::identity(), goal).unwrap(),
            flow: SdfFlow::new(Counted(circle(), &calls), cut(), FlowSolver::Convex),
            variant,
            friction: None,
        },
        config: ControllerConfig {
            condition_limit: 1.0,
            base_at_state,
            ..ControllerConfig::default()
        },
    };
    for fallback in [ApproachFallback::Removed, ApproachFallback::Tapered] {
        for (variant, base_at_state, searches) in [
            (Change::Sdc, true, 1),
            (Change::Sddc, true, 1),
            (Change::Sddc, false, 1),
            (Change::Sdc, false, 2),
        ] {
            let reference = controller(goal, fallback);
            let mut c = counted(variant, base_at_state);
            c.config.fallback = fallback;
            let mut r = reference;
            r.field.variant = variant;
            r.config.base_at_state = base_at_state;
            for q in [Vector2::new(-0.75, 0.05), Vector2::new(0.2, 0.72)] {
                calls.set(0);
                let s = c.step(&q).unwrap();
                assert!(s.flags.contains(Flags::ILL_CONDITIONED), "{q}");
                assert_eq!(calls.get(), searches, "{variant:?} {base_at_state} at {q}");
                assert_eq!(s, r.step(&q).unwrap(), "{variant:?} {base_at_state} at {q}");
                let base = r.field.base.velocity(&q).unwrap();
                assert_eq!(s.base_velocity, base);
                assert_eq!(s.gamma, circle().distance_grad_hess_q(&q).0);
            }
        }
    }
}
