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
use reports::cost_model::CostRow;
use reports::timing::{
    PAPER_NCDS_MS, TimingCell, median, paper_table_iii, paper_table_iv, solver_label,
};
use scenario::avoid::{self, AvoidConfig, CanonicalSdf, InScene, Method, SdfKind};
use scenario::obstacles::ObstacleKind;
use scenario::skill::Skill;
use scenario::skill::mean_demo_speed;

mod robot;
pub use robot::*;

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

/// What the LASA tables' cells (III, IV and the cost model's) are measured on: the skill and
/// fields prepared by the caller (trained, fitted or loaded), the placement and the states of
/// the rollout past it.
pub struct LasaCells<'a> {
    /// The shape.
    pub shape: &'a Shape,
    /// The skill every method bends.
    pub skill: &'a Skill<2>,
    /// The circle's fields, one per column.
    pub learned: &'a [(SdfKind, CanonicalSdf)],
    /// The circle's placement ([`first_circle_placement`]).
    pub placement: &'a scenario::bench::Placement,
    /// The states the cells are timed on ([`rollout_states`]).
    pub states: &'a [Vector<2>],
    /// Passes over the states per cell and round.
    pub passes: usize,
    /// Rounds (each cell is the median of its rounds).
    pub rounds: usize,
    /// Measure Table III (steps per method and field, the skill alone, the cost model's own
    /// cells).
    pub table_iii: bool,
    /// Measure Table IV (flows and lean SDC steps per solver and field).
    pub table_iv: bool,
}

/// Measures the LASA cells of `c` in rounds, one round after the other; `progress(done,
/// total)` after each cell. Returns the cells (each the median of its rounds) and the cost
/// model's rows for them.
pub fn measure_lasa_cells(
    c: &LasaCells<'_>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<(Vec<TimingCell>, Vec<CostRow>)> {
    let step_rows: [(&str, Method, LasaPath); 6] = [
        ("SDC", Method::Sdc, LasaPath::Step),
        ("SDC, lean", Method::Sdc, LasaPath::LeanStep),
        ("SDDC", Method::Sddc, LasaPath::Step),
        ("DT", Method::Dt, LasaPath::Step),
        ("MM", Method::Mm, LasaPath::Step),
        ("ARPF", Method::Arpf, LasaPath::Step),
    ];
    let solvers = [
        FlowSolver::Convex,
        FlowSolver::Euler { steps: 10 },
        FlowSolver::Rk4 { steps: 10 },
    ];
    // The fitted fields whose arithmetic is counted, with their names in the cost rows.
    let counted: Vec<(&str, &CanonicalSdf)> = [
        (SdfKind::Mlp, "MLP"),
        (SdfKind::Bp, "BP"),
        (SdfKind::Hm, "HM"),
    ]
    .into_iter()
    .filter_map(|(kind, name)| {
        let field = c.learned.iter().find(|(k, _)| *k == kind)?;
        Some((name, &field.1))
    })
    .collect();
    let mut cost_paths: Vec<(String, CostPath, Option<&CanonicalSdf>)> = Vec::new();
    if matches!(c.skill, Skill::Ncds(_)) {
        cost_paths.push(("NCDS velocity".into(), CostPath::NcdsVelocity, None));
        cost_paths.push((
            "NCDS velocity and Jacobian".into(),
            CostPath::NcdsVelocityJacobian,
            None,
        ));
    }
    for &(name, field) in &counted {
        cost_paths.push((
            format!("{name} SDF: value, gradient"),
            CostPath::SdfGradient,
            Some(field),
        ));
        cost_paths.push((
            format!("{name} SDF: value, gradient, Hessian"),
            CostPath::SdfHessian,
            Some(field),
        ));
    }
    if !c.table_iii {
        cost_paths.clear();
    }
    let per_round = usize::from(c.table_iii)
        * (step_rows.len() * c.learned.len() + 1 + cost_paths.len())
        + usize::from(c.table_iv) * 2 * solvers.len() * c.learned.len();
    let total = (c.rounds * per_round) as u64;
    let done = std::cell::Cell::new(0u64);
    let progress = std::cell::RefCell::new(progress);
    let tick = || {
        done.set(done.get() + 1);
        (progress.borrow_mut())(done.get(), total);
    };
    let cell = |field: &CanonicalSdf,
                method: Method,
                kind: SdfKind,
                solver: FlowSolver,
                path: LasaPath| {
        tick();
        let config = cell_config(c.placement, method, kind, solver);
        lasa_cell_us(c.shape, c.skill, field, &config, c.states, path, c.passes)
            .with_context(|| format!("{method:?} {path:?} on {}", column(kind)))
    };
    let mut cells = Vec::new();
    in_rounds(c.rounds, &mut cells, || {
        let mut round = Vec::with_capacity(per_round);
        for (k, field) in c.learned {
            let col = column(*k);
            for (row, method, path) in step_rows.into_iter().filter(|_| c.table_iii) {
                let us = cell(field, method, *k, FlowSolver::Convex, path)?;
                let paper = paper_table_iii(method, *k);
                round.push(TimingCell::new("III", row, col, us, paper));
            }
            for solver in solvers.into_iter().filter(|_| c.table_iv) {
                let label = solver_label(solver);
                let flow = cell(field, Method::Sdc, *k, solver, LasaPath::Flow)?;
                let paper = Some(paper_table_iv(solver, *k));
                round.push(TimingCell::new(
                    "IV",
                    &format!("flow, {label}"),
                    col,
                    flow,
                    paper,
                ));
                let step = cell(field, Method::Sdc, *k, solver, LasaPath::LeanStep)?;
                let row = format!("SDC step (lean), {label}");
                round.push(TimingCell::new("IV", &row, col, step, None));
            }
        }
        if let Some((k, field)) = c.learned.first().filter(|_| c.table_iii) {
            // The skill alone does not depend on the field: one cell, in its own column.
            let us = cell(field, Method::Sdc, *k, FlowSolver::Convex, LasaPath::Skill)?;
            let paper = Some(PAPER_NCDS_MS);
            let row = match c.skill {
                Skill::Ncds(_) => "NCDS alone",
                Skill::Flow(_) => "flow skill alone",
            };
            round.push(TimingCell::new("III", row, "—", us, paper));
        }
        for (row, path, field) in &cost_paths {
            let field = field
                .or(c.learned.first().map(|(_, f)| f))
                .context("no field")?;
            tick();
            let us = cost_path_us(c.shape, c.skill, field, c.states, *path, c.passes)
                .with_context(|| format!("cost model: {row}"))?;
            round.push(TimingCell::new("cost", row, "µs", us, None));
        }
        Ok(round)
    })?;
    let mut costs = Vec::new();
    let own = |row: &str| ("cost", row.to_string(), "µs".to_string());
    if let (true, Skill::Ncds(skill)) = (c.table_iii, c.skill) {
        let ncds_bytes = layer_bytes(skill.weights().layers.iter().map(|l| (l.rows, l.cols)));
        costs.push(CostRow {
            label: "NCDS velocity (D = 2, 2 × 100, 8 nodes)".into(),
            cell: own("NCDS velocity"),
            flops: skill.flops_velocity(),
            at_least: false,
            weight_bytes: ncds_bytes,
        });
        costs.push(CostRow {
            label: "NCDS velocity and Jacobian".into(),
            cell: own("NCDS velocity and Jacobian"),
            flops: skill.flops_velocity_and_jacobian(),
            at_least: false,
            weight_bytes: ncds_bytes,
        });
    }
    for &(name, field) in &counted {
        let (plain, hess) = (
            sdf_flops(field, false).with_context(|| format!("{name} count"))?,
            sdf_flops(field, true).with_context(|| format!("{name} count"))?,
        );
        let bytes = sdf_weight_bytes(field).with_context(|| format!("{name} weights"))?;
        if c.table_iii {
            costs.push(CostRow {
                label: format!("{name} SDF: value, gradient"),
                cell: own(&format!("{name} SDF: value, gradient")),
                flops: plain,
                at_least: false,
                weight_bytes: bytes,
            });
            costs.push(CostRow {
                label: format!("{name} SDF: value, gradient, Hessian (one jet)"),
                cell: own(&format!("{name} SDF: value, gradient, Hessian")),
                flops: hess,
                at_least: false,
                weight_bytes: bytes,
            });
        }
        if c.table_iv {
            for (solver, jets) in [("Convex", 1), ("Euler-10", 10), ("RK4-10", 40)] {
                costs.push(CostRow {
                    label: format!(
                        "{name} flow ψ, J_ψ, {solver} ({jets} jet{})",
                        if jets == 1 { "" } else { "s" }
                    ),
                    cell: ("IV", format!("flow, {solver}"), name.into()),
                    flops: hess * jets,
                    at_least: true,
                    weight_bytes: bytes,
                });
            }
        }
    }
    Ok((cells, costs))
}

/// Measures the cells `once` lists `rounds` times, one round after the other, and appends
/// each cell's median over the rounds.
pub fn in_rounds(
    rounds: usize,
    cells: &mut Vec<TimingCell>,
    mut once: impl FnMut() -> Result<Vec<TimingCell>>,
) -> Result<()> {
    let measured = (0..rounds).map(|_| once()).collect::<Result<Vec<_>>>()?;
    cells.extend(reports::timing::combine_rounds(&measured)?);
    Ok(())
}

/// The column of a field kind in the timing tables.
pub fn column(k: SdfKind) -> &'static str {
    match k {
        SdfKind::Gp => "GP",
        SdfKind::Mlp => "MLP",
        SdfKind::Bp => "BP",
        SdfKind::Hm => "HM",
    }
}
