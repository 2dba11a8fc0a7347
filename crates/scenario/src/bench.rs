//! The LASA benchmark's plan (docs/method.md §6): seeded obstacle placements on a skill's own
//! paths and the grid of methods × distance fields × solvers × barrier gains over them, as jobs
//! that each run one scenario (the runner and its files are the I/O layer's).
//!
//! A *job* is one placement of one obstacle with one method, field, solver and `s_grad`; it
//! rolls out from the start of the demonstration whose path the obstacle was placed on (the
//! paper's "40 trajectories per obstacle, each with a different obstacle position").
//! Choices: `docs/decisions/0012-lasa-benchmark.md`.

use anyhow::{Context, Result, bail};
use fields::{DistanceField, Vector};
use formats::lasa::Shape;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::avoid::{self, AvoidConfig, Method, ObstacleAt, PairMetrics, SdfKind, SolverKind};
use crate::obstacles::ObstacleKind;
use crate::skill::{Skill, extent};

mod plan;
pub use plan::{plan, shape_placements};

/// Placements per obstacle in the paper's study.
pub const PLACEMENTS: usize = 40;

/// Placements lie between these fractions of the path's arc length.
pub const PATH_WINDOW: [f64; 2] = [0.25, 0.75];

/// Standard deviation of the lateral jitter, as a fraction of the shape's extent.
pub const LATERAL_JITTER: f64 = 0.03;

/// Obstacle sizes are this fraction of the extent times a factor uniform in
/// [`SIZE_SPREAD`].
pub const SIZE_FRACTION: f64 = 0.2;

/// See [`SIZE_FRACTION`].
pub const SIZE_SPREAD: [f64; 2] = [0.8, 1.2];

/// The goal and every demonstration start keep at least this fraction of the extent from a
/// placed obstacle.
pub const CLEARANCE: f64 = 0.05;

/// A row of the paper's tables: a method with or without the swept factor (the paper's row
/// labels), and with or without the compact-support barrier (a row the paper does not have).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct TableRow {
    /// The method.
    pub method: Method,
    /// Barrier times the swept factor (SDT and DT only).
    pub swept: bool,
    /// The barrier cut off by the compact support [`SUPPORT`] (SDT only).
    #[serde(default, skip_serializing_if = "is_false")]
    pub support: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl TableRow {
    /// The paper's label, e.g. `SDC_inv,swept`; `,support` for the compact support.
    pub fn label(self) -> String {
        let base = match (self.method, self.swept) {
            (Method::Mm, _) => "MM".into(),
            (Method::Arpf, _) => "ARPF".into(),
            (m, false) => format!("{}_inv", m.label()),
            (m, true) => format!("{}_inv,swept", m.label()),
        };
        if self.support {
            format!("{base},support")
        } else {
            base
        }
    }
}

/// The compact support `[start, end]` of the `,support` rows, scene units (decision 0009:
/// the barrier is the paper's below `start` and vanishes beyond `end`; a placed obstacle is
/// 1.6–2.4 scene units across).
pub const SUPPORT: [f64; 2] = [1.0, 3.0];

/// Rows beyond the paper's: SDDC and SDC with the compact-support barrier.
pub const SUPPORT_ROWS: [TableRow; 2] = [
    TableRow {
        method: Method::Sddc,
        swept: false,
        support: true,
    },
    TableRow {
        method: Method::Sdc,
        swept: false,
        support: true,
    },
];

/// The rows of the paper's Table II, in its order.
pub const TABLE_II: [TableRow; 8] = [
    TableRow {
        method: Method::Sddc,
        swept: false,
        support: false,
    },
    TableRow {
        method: Method::Sddc,
        swept: true,
        support: false,
    },
    TableRow {
        method: Method::Sdc,
        swept: false,
        support: false,
    },
    TableRow {
        method: Method::Sdc,
        swept: true,
        support: false,
    },
    TableRow {
        method: Method::Dt,
        swept: false,
        support: false,
    },
    TableRow {
        method: Method::Dt,
        swept: true,
        support: false,
    },
    TableRow {
        method: Method::Mm,
        swept: false,
        support: false,
    },
    TableRow {
        method: Method::Arpf,
        swept: false,
        support: false,
    },
];

/// One obstacle position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// The obstacle.
    pub obstacle: ObstacleKind,
    /// Index among the obstacle's placements.
    pub index: usize,
    /// The demonstration (1-based) whose skill path the obstacle sits on.
    pub demo: usize,
    /// Where along that path (fraction of its arc length, before the jitter).
    pub fraction: f64,
    /// Centre, dataset units.
    pub center: [f64; 2],
    /// Size (longer side of the bounding box), dataset units.
    pub size: f64,
    /// A second obstacle of the same kind further along the same path (the two-circle scene
    /// of the paper's Fig. 14, [`two_circle_placements`]); `None` for one obstacle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second: Option<ObstacleAt>,
}

impl Placement {
    /// The scene's name: the obstacle's, or "two circles".
    pub fn scene(&self) -> &'static str {
        match self.second {
            Some(_) => TWO_CIRCLES,
            None => self.obstacle.name(),
        }
    }
}

/// The name of the two-circle scene.
pub const TWO_CIRCLES: &str = "two circles";

/// Where along the path the two circles of [`two_circle_placements`] are drawn (fractions of
/// its arc length).
pub const TWO_CIRCLE_WINDOWS: [[f64; 2]; 2] = [[0.2, 0.45], [0.55, 0.8]];

/// A point on `path` at arc fraction `u`, moved sideways by `jitter` (in units of the normal).
fn jittered_point(path: &fields::Trajectory, u: f64, jitter: f64) -> Result<Vector<2>> {
    let p = Vector::<2>::from(avoid::point_along(path, u)?);
    let ahead = Vector::<2>::from(avoid::point_along(path, u + 0.01)?);
    let behind = Vector::<2>::from(avoid::point_along(path, u - 0.01)?);
    let t = ahead - behind;
    let normal = if t.norm() > 0.0 {
        Vector::<2>::new(-t.y, t.x) / t.norm()
    } else {
        Vector::<2>::zeros()
    };
    Ok(p + normal * jitter)
}

/// "the skill's paths are a–b % of the extent long": why no placement may fit.
fn path_lengths(paths: &[fields::Trajectory], extent: f64) -> String {
    let lengths: Vec<f64> = paths
        .iter()
        .map(|p| metrics::path_length(p.states()).unwrap_or(0.0) / extent)
        .collect();
    let lo = lengths.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = lengths.iter().copied().fold(0.0, f64::max);
    format!(
        "the skill's paths from the starts are {:.0}–{:.0} % of the extent long",
        100.0 * lo,
        100.0 * hi
    )
}

/// Draws per placement in its own slice of the window before the whole window is tried.
pub const DRAWS: usize = 100;

/// A fraction of `window` for placement `k` of `count`: uniform in its own slice for the first
/// [`DRAWS`] attempts, then uniform over the whole window (a slice can lie entirely where the
/// path passes the goal or another demonstration's start).
fn stratified(
    window: [f64; 2],
    k: usize,
    count: usize,
    attempt: usize,
    rng: &mut ChaCha8Rng,
) -> f64 {
    let width = window[1] - window[0];
    if attempt < DRAWS {
        window[0] + width * (k as f64 + rng.random::<f64>()) / count as f64
    } else {
        window[0] + width * rng.random::<f64>()
    }
}

/// `obstacle` placed at `center` with `size` (dataset units).
fn placed_obstacle(
    obstacle: ObstacleKind,
    center: Vector<2>,
    size: f64,
) -> fields::Placed2<fields::Scaled<fields::Shape2>> {
    fields::Placed2::new(
        fields::Scaled {
            field: obstacle.shape(),
            scale: size / crate::obstacles::SIZE,
        },
        center,
        0.0,
    )
}

/// The skill's paths from every demonstration start, the goal and the starts.
fn paths_goal_starts(
    shape: &Shape,
    skill: &Skill<2>,
    obstacle: ObstacleKind,
) -> Result<(Vec<fields::Trajectory>, Vector<2>, Vec<Vector<2>>)> {
    let probe = AvoidConfig::new(obstacle, [0.0, 0.0], 1.0, Method::Sdc);
    let paths = (0..shape.demos.len())
        .map(|d| avoid::skill_rollout(shape, skill, d, &probe))
        .collect::<Result<Vec<_>>>()?;
    if paths.is_empty() {
        bail!("{} has no demonstrations", shape.name);
    }
    let goal = fields::ContractiveSystem::attractor(skill);
    let starts: Vec<Vector<2>> = shape
        .demos
        .iter()
        .map(|d| {
            d.trajectory
                .states()
                .vector::<2>(0)
                .context("empty demonstration")
        })
        .collect::<Result<_>>()?;
    Ok((paths, goal, starts))
}

/// `count` seeded scenes of two circles on the skill's paths: scene `k` on the path from demo
/// `k mod 7`, one circle at a stratified fraction of [`TWO_CIRCLE_WINDOWS`]`[0]` and one of
/// `[1]`, each moved sideways and sized by the single-obstacle rules; redrawn as
/// [`placements`] are until the goal and every start keep [`CLEARANCE`] from both and the
/// circles' gap is at least [`CLEARANCE`] (a passage, not a wall).
pub fn two_circle_placements(
    shape: &Shape,
    skill: &Skill<2>,
    count: usize,
    seed: u64,
) -> Result<Vec<Placement>> {
    let obstacle = ObstacleKind::Circle;
    let ext = extent(shape);
    let (paths, goal, starts) = paths_goal_starts(shape, skill, obstacle)?;
    // Its own stream: the single-circle placements stay what they were.
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(31).wrapping_add(1000));
    let mut out = Vec::with_capacity(count);
    for k in 0..count {
        let mut found = None;
        for (attempt, demo) in (0..paths.len())
            .flat_map(|d| std::iter::repeat_n((k + d) % paths.len(), 2 * DRAWS))
            .enumerate()
        {
            let mut circles = [(Vector::<2>::zeros(), 0.0, 0.0); 2];
            for (c, window) in circles.iter_mut().zip(TWO_CIRCLE_WINDOWS) {
                let u = stratified(window, k, count, attempt % (2 * DRAWS), &mut rng);
                let jitter: f64 = StandardNormal.sample(&mut rng);
                let center = jittered_point(&paths[demo], u, jitter * LATERAL_JITTER * ext.size)?;
                let size =
                    SIZE_FRACTION * ext.size * rng.random_range(SIZE_SPREAD[0]..SIZE_SPREAD[1]);
                *c = (center, size, u);
            }
            let clear = circles.iter().all(|&(center, size, _)| {
                let placed = placed_obstacle(obstacle, center, size);
                std::iter::once(&goal)
                    .chain(&starts)
                    .all(|q| placed.distance(q) > CLEARANCE * ext.size)
            });
            let [(c1, s1, u1), (c2, s2, _)] = circles;
            // Circles: the gap between them is the centre distance less both radii.
            let gap = (c1 - c2).norm() - 0.5 * (s1 + s2);
            if clear && gap >= CLEARANCE * ext.size {
                found = Some(Placement {
                    obstacle,
                    index: k,
                    demo: demo + 1,
                    fraction: u1,
                    center: [c1.x, c1.y],
                    size: s1,
                    second: Some(ObstacleAt {
                        center: [c2.x, c2.y],
                        size: s2,
                    }),
                });
                break;
            }
        }
        out.push(found.with_context(|| {
            format!(
                "no two-circle scene {k} on {} keeps the goal and starts clear ({})",
                shape.name,
                path_lengths(&paths, ext.size)
            )
        })?);
    }
    Ok(out)
}

/// `count` seeded placements of `obstacle` on the skill's paths from the demonstration starts:
/// placement `k` on the path from demo `k mod 7`, at a stratified fraction of its arc length in
/// [`PATH_WINDOW`], moved sideways by a normal jitter and sized by [`SIZE_FRACTION`] ×
/// [`SIZE_SPREAD`]; redrawn until the goal and every start keep [`CLEARANCE`] from it
/// ([`DRAWS`] times in its slice of the window, as often again anywhere in the window, then
/// the same on the next demonstration's path, and so on).
pub fn placements(
    shape: &Shape,
    skill: &Skill<2>,
    obstacle: ObstacleKind,
    count: usize,
    seed: u64,
) -> Result<Vec<Placement>> {
    let ext = extent(shape);
    let (paths, goal, starts) = paths_goal_starts(shape, skill, obstacle)?;
    let kind_index = crate::obstacles::ALL_OBSTACLES
        .iter()
        .position(|k| *k == obstacle)
        .unwrap_or(0) as u64;
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(31).wrapping_add(kind_index));
    let mut out = Vec::with_capacity(count);
    for k in 0..count {
        let mut found = None;
        // The path from demo k mod 7 first, then the next ones (a skill's path can stall close
        // to its start, where nothing keeps the start clear).
        for (attempt, demo) in (0..paths.len())
            .flat_map(|d| std::iter::repeat_n((k + d) % paths.len(), 2 * DRAWS))
            .enumerate()
        {
            let u = stratified(PATH_WINDOW, k, count, attempt % (2 * DRAWS), &mut rng);
            let jitter: f64 = StandardNormal.sample(&mut rng);
            let center = jittered_point(&paths[demo], u, jitter * LATERAL_JITTER * ext.size)?;
            let size = SIZE_FRACTION * ext.size * rng.random_range(SIZE_SPREAD[0]..SIZE_SPREAD[1]);
            let placed = placed_obstacle(obstacle, center, size);
            let clear = std::iter::once(&goal)
                .chain(&starts)
                .all(|q| placed.distance(q) > CLEARANCE * ext.size);
            if clear {
                found = Some(Placement {
                    obstacle,
                    index: k,
                    demo: demo + 1,
                    fraction: u,
                    center: [center.x, center.y],
                    size,
                    second: None,
                });
                break;
            }
        }
        out.push(found.with_context(|| {
            format!(
                "no placement {k} of the {} on {} keeps the goal and starts clear ({})",
                obstacle.name(),
                shape.name,
                path_lengths(&paths, ext.size)
            )
        })?);
    }
    Ok(out)
}

/// One run of the benchmark.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// LASA shape.
    pub shape: String,
    /// Where the obstacle is.
    pub placement: Placement,
    /// Method and swept factor.
    pub variant: TableRow,
    /// Distance field.
    pub sdf: SdfKind,
    /// Flow solver (flow methods).
    pub solver: SolverKind,
    /// Barrier gain; `None`: the method's default (0.1, SDDC 0.05).
    pub s_grad: Option<f64>,
}

impl Job {
    /// A file-name-safe identifier, unique within a benchmark.
    pub fn id(&self) -> String {
        let p = &self.placement;
        format!(
            "{}-{}-{:02}-{}-{}-{}-s{}",
            self.shape,
            p.scene().replace(' ', "-"),
            p.index,
            self.variant.label().replace(',', "-"),
            self.sdf.name(),
            self.solver.name(),
            self.s_grad
                .map_or("default".to_string(), |s| format!("{s}")),
        )
    }

    /// The scenario settings of the job.
    pub fn config(&self) -> AvoidConfig {
        let p = &self.placement;
        let mut c = AvoidConfig::new(p.obstacle, p.center, p.size, self.variant.method);
        c.swept = self.variant.swept;
        c.sdf = self.sdf;
        c.solver = self.solver;
        if let Some(s) = self.s_grad {
            c.s_grad = s;
        }
        if self.variant.support {
            c.support = Some(SUPPORT);
        }
        c.only_demo = Some(p.demo);
        c.extra.extend(p.second);
        c
    }
}

/// What one job gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobResult {
    /// [`Job::id`].
    pub id: String,
    /// The job.
    pub job: Job,
    /// The barrier gain used.
    pub s_grad: f64,
    /// Dataset units per scene unit (the scene spans 10): divide dataset lengths by it to
    /// compare across shapes.
    pub scale: f64,
    /// The rollout's metrics (dataset units, see [`PairMetrics`]); `None` if the job failed.
    pub metrics: Option<PairMetrics>,
    /// Why the job failed (the scenario could not be run), if it did.
    pub error: Option<String>,
}

impl JobResult {
    /// Ran, collision-free by the ground truth and at the goal.
    pub fn success(&self) -> bool {
        self.metrics
            .as_ref()
            .is_some_and(|m| m.collision_free && m.reached_goal)
    }
}
