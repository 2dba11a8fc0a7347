//! Wall-time measurements of the hot paths for `cargo xtask bench-timing`: one cell per
//! figure of the paper's timing tables (III, IV, VI, Fig. 13), each the median over repeated
//! passes on one thread, with the paper's figure beside it.
//!
//! A LASA cell is measured on the states a real rollout visits: the benchmark's first circle
//! placement on the shape, the modulated rollout from that placement's demonstration start is
//! run once, and the step (or the flow) is then timed over exactly those states, pass after
//! pass; a pass's mean time per call is one sample and the cell is the median of the samples.
//! Criterion benches remain the per-function source of truth; these cells put every figure
//! of a paper table side by side under one protocol.

use std::time::Instant;

use anyhow::{Context, Result, bail};
use diffeo_flow::FlowSolver;
use fields::{Vector, VectorField};
use formats::lasa::Shape;
use ncds::Ncds;
use reports::timing::median;
use scenario::avoid::{self, AvoidConfig, CanonicalSdf, InScene, Method, SdfKind};
use scenario::obstacles::ObstacleKind;
use scenario::skill::mean_demo_speed;

/// The median over `passes` passes of the mean time (µs) of `f` per item; every pass calls
/// `f` once on each item, in order. One warm-up pass is not counted.
pub fn median_pass_us<T>(items: &[T], passes: usize, mut f: impl FnMut(&T)) -> Result<f64> {
    if items.is_empty() || passes == 0 {
        bail!("nothing to time: {} items, {passes} passes", items.len());
    }
    for x in items {
        f(x);
    }
    let samples: Vec<f64> = (0..passes)
        .map(|_| {
            let start = Instant::now();
            for x in items {
                f(x);
            }
            start.elapsed().as_secs_f64() * 1e6 / items.len() as f64
        })
        .collect();
    Ok(median(&samples))
}

/// The circle placement the LASA cells use: the benchmark's first ([`bench::placements`]).
pub fn first_circle_placement(
    shape: &Shape,
    skill: &scenario::skill::Skill<2>,
    seed: u64,
) -> Result<scenario::bench::Placement> {
    scenario::bench::placements(shape, skill, ObstacleKind::Circle, 1, seed)?
        .into_iter()
        .next()
        .context("no placement")
}

/// The states of a real rollout on `shape`, in the scene frame, on which LASA cells are timed:
/// the modulated SDC rollout (Convex, exact circle) past `placement`, from its
/// demonstration's start.
pub fn rollout_states(
    shape: &Shape,
    skill: &scenario::skill::Skill<2>,
    placement: &scenario::bench::Placement,
) -> Result<Vec<Vector<2>>> {
    let config = cell_config(placement, Method::Sdc, SdfKind::Gp, FlowSolver::Convex);
    let exact = avoid::canonical(SdfKind::Gp, ObstacleKind::Circle, None)?;
    let (report, log) = avoid::run(shape, skill, &exact, &config, &scenario::NoClock)?;
    let rollout = log.rollouts.first().context("no rollout")?;
    Ok(rollout
        .modulated
        .iter()
        .map(|s| report.frame.to_scene(&Vector::<2>::from_column_slice(&s.q)))
        .collect())
}

/// The scenario of a LASA cell: `method` on `field` with `solver`, the circle at `placement`,
/// rolled out from its demonstration's start.
pub fn cell_config(
    placement: &scenario::bench::Placement,
    method: Method,
    field: SdfKind,
    solver: FlowSolver,
) -> AvoidConfig {
    let p = placement;
    let mut config = AvoidConfig::new(ObstacleKind::Circle, p.center, p.size, method);
    config.sdf = field;
    (config.solver, config.flow_steps) = match solver {
        FlowSolver::Convex => (avoid::SolverKind::Convex, config.flow_steps),
        FlowSolver::Euler { steps } => (avoid::SolverKind::Euler, steps),
        FlowSolver::Rk4 { steps } => (avoid::SolverKind::Rk4, steps),
    };
    config.only_demo = Some(p.demo);
    config
}

/// What is timed in a LASA cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LasaPath {
    /// One control step of the method as the benchmark executes it (fallbacks, speed limit;
    /// SDC also evaluates the skill at the state for the log).
    Step,
    /// One SDC/SDDC control step that evaluates the skill only where the velocity needs it
    /// (`ControllerConfig::base_at_state` off): what a robot's control loop runs.
    LeanStep,
    /// The flow alone: `ψ(y)` and `J_ψ(y)` (one forward-sensitivity pass).
    Flow,
    /// The skill's velocity alone (either model).
    Skill,
}

/// The median time (µs) of `path` for the scenario `config` over `states` (scene frame).
pub fn lasa_cell_us(
    shape: &Shape,
    skill: &scenario::skill::Skill<2>,
    learned: &CanonicalSdf,
    config: &AvoidConfig,
    states: &[Vector<2>],
    path: LasaPath,
    passes: usize,
) -> Result<f64> {
    let ext = scenario::skill::extent(shape);
    let goal = fields::ContractiveSystem::attractor(skill);
    let frame = avoid::SceneFrame::new(&goal, &ext);
    let in_scene = InScene { skill, frame };
    let field = avoid::scenario_field(in_scene, learned, config, mean_demo_speed(shape))?;
    let mut controller = avoid::scenario_controller(shape, field, config, &frame);
    controller.config.base_at_state = path != LasaPath::LeanStep;
    let solver = controller.field.flow.solver;
    match path {
        LasaPath::Step | LasaPath::LeanStep => median_pass_us(states, passes, |z| {
            let _ = std::hint::black_box(avoid::method_step(
                &controller,
                config,
                std::hint::black_box(z),
            ));
        }),
        LasaPath::Flow => median_pass_us(states, passes, |z| {
            let _ = std::hint::black_box(
                controller
                    .field
                    .flow
                    .flow_with(std::hint::black_box(z), solver),
            );
        }),
        LasaPath::Skill => median_pass_us(states, passes, |z| {
            let _ = std::hint::black_box(in_scene.velocity(std::hint::black_box(z)));
        }),
    }
}

/// The robot's timing scene: a 7-D skill, the configurations steps are timed at and the scene
/// cloud drawn around them.
pub struct RobotScene<'a> {
    /// The robot.
    pub panda: &'a kinematics_panda::Panda,
    /// Its collision meshes (ground truth for the cloud's clearance, surface samples).
    pub meshes: &'a kinematics_panda::RobotMeshes,
    /// Its distance field.
    pub rdf: &'a kinematics_panda::RobotSdf,
    /// The joint-space skill (an NCDS of the default size; the cost of a step does not depend
    /// on its weights).
    pub skill: Ncds<7>,
    /// Configurations the steps are timed at.
    pub configurations: Vec<Vector<7>>,
}

/// Barrier of the robot scenes: `s_grad` 0.05 m, `t_save` 0.02 m.
pub const ROBOT_BARRIER: diffeo_flow::InverseBarrier = diffeo_flow::InverseBarrier {
    s_grad: 0.05,
    t_save: 0.02,
};

/// Clearance (m, exact mesh distance) every scene point keeps from the robot at every timed
/// configuration, so each step runs the method rather than its inside-the-margin fallback.
pub const CLOUD_CLEARANCE: f64 = 0.05;

impl<'a> RobotScene<'a> {
    /// `count` configurations on the straight joint-space line from the ready pose to a second
    /// pose (shoulder and elbow moved by 0.4 rad, wrist by 0.3), and an untrained NCDS
    /// (2 × 100 tanh, 8 nodes) converging to the ready pose.
    pub fn new(
        panda: &'a kinematics_panda::Panda,
        meshes: &'a kinematics_panda::RobotMeshes,
        rdf: &'a kinematics_panda::RobotSdf,
        count: usize,
    ) -> Result<Self> {
        let ready = crate::panda::ready();
        let offset = Vector::<7>::from_column_slice(&[0.4, 0.4, 0.0, 0.4, 0.0, 0.3, 0.0]);
        let configurations = (0..count.max(1))
            .map(|k| ready + offset * (k as f64 / count.max(2).saturating_sub(1) as f64))
            .collect();
        let norm = ncds::Normalisation {
            goal: ready.as_slice().to_vec(),
            scale: 1.0,
            time_scale: 1.0,
        };
        let weights = ncds::NcdsWeights::initial(7, &[100, 100], 8, 1e-3, norm, 0)?;
        Ok(Self {
            panda,
            meshes,
            rdf,
            skill: Ncds::<7>::new(&weights)?,
            configurations,
        })
    }

    /// `count` seeded scene points, uniform in the box `[0.1, 1.0] × [−0.6, 0.6] × [0, 1.0]` m
    /// in front of the robot, each at least [`CLOUD_CLEARANCE`] from it at every timed
    /// configuration.
    pub fn cloud(&self, count: usize, seed: u64) -> Vec<nalgebra::Point3<f64>> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let poses: Vec<_> = self
            .configurations
            .iter()
            .map(|q| self.panda.forward_kinematics(q))
            .collect();
        let mut out = Vec::with_capacity(count);
        while out.len() < count {
            let x = nalgebra::Point3::new(
                rng.random_range(0.1..1.0),
                rng.random_range(-0.6..0.6),
                rng.random_range(0.0..1.0),
            );
            if poses
                .iter()
                .all(|p| self.meshes.distance(p, &x).0 > CLOUD_CLEARANCE)
            {
                out.push(x);
            }
        }
        out
    }

    /// The median time (µs) of one lean SDC control step against `distance` with `solver`
    /// over the first `configurations` timed configurations.
    pub fn sdc_step_us<G: fields::ConfigDistanceField<7> + Copy>(
        &self,
        distance: G,
        solver: FlowSolver,
        configurations: usize,
        passes: usize,
    ) -> Result<f64> {
        let controller = diffeo_flow::Controller {
            field: diffeo_flow::Transformed {
                base: &self.skill,
                flow: diffeo_flow::SdfFlow::new(distance, ROBOT_BARRIER, solver),
                variant: diffeo_flow::Change::Sdc,
                friction: None,
            },
            config: diffeo_flow::ControllerConfig {
                base_at_state: false,
                ..diffeo_flow::ControllerConfig::default()
            },
        };
        let n = configurations.clamp(1, self.configurations.len());
        median_pass_us(&self.configurations[..n], passes, |q| {
            let _ = std::hint::black_box(controller.step(std::hint::black_box(q)));
        })
    }
}

/// Rows of the cost model's hot paths that [`cost_path_us`] times on their own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CostPath {
    /// [`Ncds::velocity_normalised`].
    NcdsVelocity,
    /// [`Ncds::velocity_and_jacobian_normalised`].
    NcdsVelocityJacobian,
    /// The learned field's value and gradient.
    SdfGradient,
    /// The learned field's value, gradient and Hessian (what the flow's sensitivity needs).
    SdfHessian,
}

/// The median time (µs) of one call of `path` over `states` (scene frame; the skill's paths
/// run on them mapped to its normalised units, as inside a step).
pub fn cost_path_us(
    shape: &Shape,
    skill: &scenario::skill::Skill<2>,
    learned: &CanonicalSdf,
    states: &[Vector<2>],
    path: CostPath,
    passes: usize,
) -> Result<f64> {
    use fields::{DistanceField, DistanceFieldHessian};
    use std::hint::black_box;
    let ext = scenario::skill::extent(shape);
    let goal = fields::ContractiveSystem::attractor(skill);
    let frame = avoid::SceneFrame::new(&goal, &ext);
    let ncds = || match skill {
        scenario::skill::Skill::Ncds(n) => Ok(n),
        scenario::skill::Skill::Flow(_) => Err(anyhow::anyhow!(
            "the NCDS cost paths need an NCDS skill, not a flow skill"
        )),
    };
    let normalised = |n: &Ncds<2>| -> Vec<Vector<2>> {
        states
            .iter()
            .map(|z| n.normalise(&frame.to_data(z)))
            .collect()
    };
    match path {
        CostPath::NcdsVelocity => {
            let n = ncds()?;
            median_pass_us(&normalised(n), passes, |q| {
                black_box(n.velocity_normalised(black_box(q)));
            })
        }
        CostPath::NcdsVelocityJacobian => {
            let n = ncds()?;
            median_pass_us(&normalised(n), passes, |q| {
                black_box(n.velocity_and_jacobian_normalised(black_box(q)));
            })
        }
        CostPath::SdfGradient => median_pass_us(states, passes, |z| {
            black_box(learned.distance_and_gradient(black_box(z)));
        }),
        CostPath::SdfHessian => median_pass_us(states, passes, |z| {
            black_box(learned.distance_gradient_hessian(black_box(z)));
        }),
    }
}

/// The counted arithmetic of one call of the learned field (value, gradient and, with
/// `hessian`, the Hessian), where a count exists (the fitted fields, the Bernstein field's
/// inside its box, and the Hilbert map's margin).
pub fn sdf_flops(learned: &CanonicalSdf, hessian: bool) -> Option<fields::FlopCount> {
    match learned {
        CanonicalSdf::Fitted(scenario::avoid::FittedSdf::Mlp(m)) => Some(m.flops(hessian)),
        CanonicalSdf::Fitted(scenario::avoid::FittedSdf::Bp(b)) => Some(b.flops(hessian)),
        CanonicalSdf::Occupancy(h) => Some(h.flops(hessian)),
        CanonicalSdf::Exact(_) => None,
    }
}

/// Bytes of `f64` weights and biases in dense layers of `(rows, cols)`.
pub fn layer_bytes(layers: impl Iterator<Item = (usize, usize)>) -> usize {
    layers.map(|(r, c)| (r * c + r) * 8).sum()
}

/// Bytes of weights one call of the learned field reads, where it has any (the fitted fields
/// and the Hilbert map).
pub fn sdf_weight_bytes(learned: &CanonicalSdf) -> Option<usize> {
    match learned {
        CanonicalSdf::Fitted(scenario::avoid::FittedSdf::Mlp(m)) => Some(layer_bytes(
            m.weights().layers.iter().map(|l| (l.rows, l.cols)),
        )),
        CanonicalSdf::Fitted(scenario::avoid::FittedSdf::Bp(b)) => Some(8 * b.weights().len()),
        CanonicalSdf::Occupancy(h) => Some(h.parameter_bytes()),
        CanonicalSdf::Exact(_) => None,
    }
}

/// The f64 multiply-add rate (GFLOP/s) one core reaches at level `isa` (or the highest level
/// below it this CPU runs), the ceiling the hand-written kernels can reach there: 12 independent chains of fused multiply-adds one vector wide
/// (enough to cover the FMA latency on two ports), the best of 5 runs of 2·10⁷ operations.
pub fn fma_peak_gflops_at(isa: fields::simd::Isa) -> f64 {
    fields::with_isa!(isa, peak_v4(), peak_v3(), peak_body::<2>())
}

/// [`fma_peak_gflops_at`] compiled for [`fields::simd::Isa::X86V3`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn peak_v3() -> f64 {
    peak_body::<4>()
}

/// [`fma_peak_gflops_at`] compiled for [`fields::simd::Isa::X86V4`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]
fn peak_v4() -> f64 {
    peak_body::<8>()
}

/// [`fma_peak_gflops_at`]'s loop at one level.
#[inline(always)]
fn peak_body<const WIDTH: usize>() -> f64 {
    const CHAINS: usize = 12;
    let (a, b) = (
        std::hint::black_box(0.999_999_9f64),
        std::hint::black_box(1e-9f64),
    );
    let iters = 10_000_000 / (CHAINS * WIDTH) * 2;
    // A plain loop, not a closure: a closure is a function of its own, compiled without the
    // caller's target features (its `mul_add` became a call of the C library's `fma`).
    let mut best: f64 = 0.0;
    for _ in 0..5 {
        let mut acc = [[1.0f64; WIDTH]; CHAINS];
        let start = Instant::now();
        for _ in 0..iters {
            for chain in acc.iter_mut() {
                for v in chain.iter_mut() {
                    *v = v.mul_add(a, b);
                }
            }
        }
        let seconds = start.elapsed().as_secs_f64();
        std::hint::black_box(&acc);
        best = best.max((iters * CHAINS * WIDTH * 2) as f64 / seconds / 1e9);
    }
    best
}
