//! Every method through the one execution step in seven dimensions (a joint space): a skill
//! contracting to its goal, a ball-shaped obstacle in the way, `diffeo_flow::execute` driving
//! SDC, SDDC, the modulation matrix, the repulsive potential and DT alike.

use baselines::{Arpf, ModulationMatrix, NaturalGradientDt};
use diffeo_flow::{
    Avoidance, Change, ControllerConfig, Flags, FlowSolver, InverseBarrier, ModulatedSkill,
    SdfFlow, Transformed, execute,
};
use fields::{ConfigDistanceField, LinearSystem, Matrix, Vector, VectorField};

const N: usize = 7;

/// `Γ(q) = ‖q − c‖ − r` in joint space, with its exact gradient and Hessian.
#[derive(Debug, Clone, Copy)]
struct Ball {
    centre: Vector<N>,
    radius: f64,
}

impl ConfigDistanceField<N> for Ball {
    fn distance_grad_hess_q(&self, q: &Vector<N>) -> (f64, Vector<N>, Matrix<N>) {
        let d = q - self.centre;
        let r = d.norm();
        let n = d / r;
        let hess = (Matrix::<N>::identity() - n * n.transpose()) / r;
        (r - self.radius, n, hess)
    }
}

fn ball() -> Ball {
    Ball {
        centre: Vector::<N>::zeros(),
        radius: 0.5,
    }
}

fn goal() -> Vector<N> {
    Vector::<N>::from_fn(|i, _| if i == 0 { 2.0 } else { 0.0 })
}

fn skill() -> LinearSystem<N> {
    LinearSystem::new(-Matrix::<N>::identity(), goal()).unwrap()
}

fn flow(solver: FlowSolver) -> SdfFlow<N, Ball, InverseBarrier> {
    SdfFlow::new(ball(), InverseBarrier::default(), solver)
}

fn config() -> ControllerConfig {
    ControllerConfig {
        dt: 0.01,
        ..ControllerConfig::default()
    }
}

/// Rolls `method` out from `start` for `steps` steps: the smallest `Γ` met, the last state and
/// every flag seen.
fn rollout<M: Avoidance<N>>(method: &M, start: Vector<N>, steps: usize) -> (f64, Vector<N>, Flags) {
    let (mut q, mut dmin, mut flags) = (start, f64::INFINITY, Flags::default());
    for _ in 0..steps {
        let s = execute(method, &config(), &q).unwrap();
        assert!(s.next.iter().all(|v| v.is_finite()), "{s:?}");
        dmin = dmin.min(ball().distance_and_grad_q(&q).0);
        flags = flags.with(s.flags);
        q = s.next;
    }
    (dmin, q, flags)
}

/// Starts behind the ball as seen from the goal, slightly off the axis in every joint.
fn starts() -> Vec<Vector<N>> {
    (0..4)
        .map(|k| {
            Vector::<N>::from_fn(|i, _| {
                if i == 0 {
                    -2.0
                } else {
                    0.03 * ((i + k) % 3) as f64 - 0.02
                }
            })
        })
        .collect()
}

#[test]
fn every_method_goes_around_the_ball_in_seven_dimensions() {
    let sdc = Transformed {
        base: skill(),
        flow: flow(FlowSolver::Rk4 { steps: 4 }),
        variant: Change::Sdc,
        friction: None,
    };
    let sddc = Transformed {
        base: skill(),
        flow: flow(FlowSolver::Rk4 { steps: 4 }),
        variant: Change::Sddc,
        friction: None,
    };
    let mm = ModulatedSkill {
        base: skill(),
        modulation: ModulationMatrix::new(ball()),
        distance: ball(),
    };
    let arpf = ModulatedSkill {
        base: skill(),
        // The paper's gain: beyond Γ − t_safe = 1 the printed potential pulls back weakly, and
        // moves the rest point by about 1.5e-5 here.
        modulation: Arpf::new(ball()),
        distance: ball(),
    };
    let dt = NaturalGradientDt {
        base: skill(),
        map: flow(FlowSolver::Convex),
    };
    // SDC and DT rest where ψ maps to the goal: ψ⁻¹(goal), 0.07 beyond it here (the inverse
    // barrier reaches that far).
    let pulled_back = sdc.flow.invert(&goal()).unwrap();
    let dt_rest = dt.map.invert(&goal()).unwrap();
    assert!((pulled_back - goal()).norm() > 0.01);
    let methods: [(&str, &dyn Avoidance<N>, f64, Vector<N>); 5] = [
        ("SDC", &sdc, 0.0, pulled_back),
        ("SDDC", &sddc, 0.0, goal()),
        ("MM", &mm, 0.0, goal()),
        ("ARPF", &arpf, 0.1, goal()),
        ("DT", &dt, 0.0, dt_rest),
    ];
    for (name, method, floor, rest) in methods {
        for start in starts() {
            let (dmin, end, _) = rollout(&method, start, 1200);
            assert!(dmin > floor, "{name} from {start}: entered (Γ_min {dmin})");
            assert!(
                (end - rest).norm() < 1e-3,
                "{name} from {start}: ends at {end}"
            );
        }
    }
    // The test has teeth: the skill alone goes straight through the ball.
    let (dmin, _, _) = rollout(
        &ModulatedSkill {
            base: skill(),
            modulation: ModulationMatrix::new(Ball {
                radius: -1e9,
                ..ball()
            }),
            distance: ball(),
        },
        starts()[0],
        1200,
    );
    assert!(dmin < -0.4, "{dmin}");
}

#[test]
fn inside_the_margin_every_method_leaves_along_the_normal_at_the_skills_speed() {
    let sdc = Transformed {
        base: skill(),
        flow: flow(FlowSolver::Convex),
        variant: Change::Sdc,
        friction: None,
    };
    let mm = ModulatedSkill {
        base: skill(),
        modulation: ModulationMatrix::new(ball()),
        distance: ball(),
    };
    let dt = NaturalGradientDt {
        base: skill(),
        map: flow(FlowSolver::Convex),
    };
    // Γ = 0.05 - inside SDC's and DT's margin t_save = 0.1; MM is undefined only for Γ ≤ 0,
    // so it is asked at Γ = −0.1 (inside the ball).
    let q_margin = Vector::<N>::from_fn(|i, _| if i == 3 { -0.55 } else { 0.0 });
    let q_inside = Vector::<N>::from_fn(|i, _| if i == 3 { -0.4 } else { 0.0 });
    let cases: [(&str, &dyn Avoidance<N>, Vector<N>); 3] = [
        ("SDC", &sdc, q_margin),
        ("DT", &dt, q_margin),
        ("MM", &mm, q_inside),
    ];
    for (name, method, q) in cases {
        let s = execute(&method, &config(), &q).unwrap();
        assert!(
            s.flags.contains(Flags::INSIDE_BARRIER),
            "{name}: {:?}",
            s.flags
        );
        let normal = ball().distance_and_grad_q(&q).1;
        let speed = skill().velocity(&q).unwrap().norm();
        assert!(
            (s.velocity - speed * normal).norm() < 1e-12,
            "{name}: {}",
            s.velocity
        );
    }
    // A non-finite state is the one error.
    let mut bad = q_margin;
    bad[6] = f64::NAN;
    assert!(execute(&sdc, &config(), &bad).is_err());
}
