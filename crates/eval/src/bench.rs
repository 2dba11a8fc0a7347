//! The LASA benchmark (method.md §6): seeded obstacle placements on a skill's own paths, the
//! grid of methods × distance fields × solvers × barrier gains over them, a resumable and
//! shardable runner, and the paper's tables with its values beside ours.
//!
//! A *job* is one placement of one obstacle with one method, field, solver and `s_grad`; it
//! rolls out from the start of the demonstration whose path the obstacle was placed on (the
//! paper's "40 trajectories per obstacle, each with a different obstacle position"). Every
//! job's result is a file of its own (`runs/<id>.json`, written atomically), so an interrupted
//! run resumes where it stopped and shards of a job array merge into exactly the results of one
//! machine. Choices: `docs/decisions/0012-lasa-benchmark.md`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use fields::{DistanceField, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::avoid::{
    self, AvoidConfig, CanonicalSdf, Method, ObstacleAt, PairMetrics, SCENE_EXTENT, SdfKind,
    SolverKind,
};
use crate::lasa::Shape;
use crate::obstacles::ObstacleKind;
use crate::skill::extent;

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

/// A method with or without the swept factor (the paper's row labels), and with or without
/// the compact-support barrier (a row the paper does not have).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Variant {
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

impl Variant {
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
pub const SUPPORT_ROWS: [Variant; 2] = [
    Variant {
        method: Method::Sddc,
        swept: false,
        support: true,
    },
    Variant {
        method: Method::Sdc,
        swept: false,
        support: true,
    },
];

/// The rows of the paper's Table II, in its order.
pub const TABLE_II: [Variant; 8] = [
    Variant {
        method: Method::Sddc,
        swept: false,
        support: false,
    },
    Variant {
        method: Method::Sddc,
        swept: true,
        support: false,
    },
    Variant {
        method: Method::Sdc,
        swept: false,
        support: false,
    },
    Variant {
        method: Method::Sdc,
        swept: true,
        support: false,
    },
    Variant {
        method: Method::Dt,
        swept: false,
        support: false,
    },
    Variant {
        method: Method::Dt,
        swept: true,
        support: false,
    },
    Variant {
        method: Method::Mm,
        swept: false,
        support: false,
    },
    Variant {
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
    skill: &crate::skill_model::Skill<2>,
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
    skill: &crate::skill_model::Skill<2>,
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
    skill: &crate::skill_model::Skill<2>,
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
    pub variant: Variant,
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

/// Which share of the jobs this process runs: every `count`-th job from `index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based.
    pub index: usize,
    /// Number of shards (≥ 1).
    pub count: usize,
}

impl Shard {
    /// The whole run.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N` (1-based `I`, as job arrays number their tasks).
    pub fn parse(text: &str) -> Result<Self> {
        let (i, n) = text
            .split_once('/')
            .with_context(|| format!("a shard is I/N, not {text:?}"))?;
        let (i, n): (usize, usize) = (
            i.trim()
                .parse()
                .with_context(|| format!("shard {text:?}"))?,
            n.trim()
                .parse()
                .with_context(|| format!("shard {text:?}"))?,
        );
        if n == 0 || i == 0 || i > n {
            bail!("shard {text:?}: need 1 ≤ I ≤ N");
        }
        Ok(Self {
            index: i - 1,
            count: n,
        })
    }

    /// Whether job number `k` (in plan order) belongs to this shard.
    pub fn owns(self, k: usize) -> bool {
        k % self.count == self.index
    }
}

/// The result file of a job in an output directory.
pub fn result_path(dir: &Path, job: &Job) -> PathBuf {
    dir.join("runs").join(format!("{}.json", job.id()))
}

/// Runs (or, where a result file exists, reloads) this shard's jobs in parallel; `fields`
/// holds the learned field of every (obstacle, kind) the jobs use. `logs`: write the MCAP log
/// of every failed job and of placement 0 of every (method, field, obstacle) into
/// `dir/logs`. `done` is called once per finished job (from any thread). The result does not
/// depend on the number of threads: every job is independent and deterministic.
pub fn run_jobs(
    shape: &Shape,
    skill: &crate::skill_model::Skill<2>,
    fields: &BTreeMap<(ObstacleKind, SdfKind), CanonicalSdf>,
    jobs: &[Job],
    shard: Shard,
    dir: &Path,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<JobResult>> {
    let mine: Vec<&Job> = jobs
        .iter()
        .enumerate()
        .filter(|(k, _)| shard.owns(*k))
        .map(|(_, j)| j)
        .collect();
    // The skill's own rollouts are the same for every job (they do not see the obstacle):
    // integrated once, by the first job that needs them.
    let skill_rollouts = std::sync::OnceLock::new();
    mine.par_iter()
        .map(|job| {
            let path = result_path(dir, job);
            if let Ok(text) = std::fs::read_to_string(&path)
                && let Ok(r) = serde_json::from_str::<JobResult>(&text)
                && r.job == **job
            {
                done();
                return Ok(r);
            }
            let learned = fields
                .get(&(job.placement.obstacle, job.sdf))
                .with_context(|| {
                    format!(
                        "no {} field of the {}",
                        job.sdf.name(),
                        job.placement.obstacle.name()
                    )
                })?;
            let config = job.config();
            // A scenario that cannot be run is a result (an error), not the end of the run.
            let shared = skill_rollouts
                .get_or_init(|| avoid::SkillRollouts::new(shape, skill, &config).ok())
                .as_ref();
            let result = match avoid::run_with(shape, skill, learned, &config, shared) {
                Ok((report, log)) => {
                    let metrics = report
                        .pairs
                        .first()
                        .cloned()
                        .with_context(|| format!("job {} gave no rollout", job.id()))?;
                    let result = JobResult {
                        id: job.id(),
                        job: (*job).clone(),
                        s_grad: config.s_grad,
                        scale: report.frame.scale,
                        metrics: Some(metrics),
                        error: None,
                    };
                    if !result.success() || job.placement.index == 0 {
                        let path = dir.join("logs").join(format!("{}.mcap", job.id()));
                        crate::mcap_log::write(&path, &log)
                            .with_context(|| format!("writing the log of job {}", job.id()))?;
                    }
                    // Fig. 6/8/9-style panels: placement 0 of every method, field and obstacle.
                    if job.placement.index == 0 && job.s_grad.is_none() {
                        let path = dir.join("figures").join(format!("{}.svg", job.id()));
                        avoid::figure(&path, shape, skill, learned, &report, &log)
                            .with_context(|| format!("drawing the figure of job {}", job.id()))?;
                    }
                    result
                }
                Err(e) => JobResult {
                    id: job.id(),
                    job: (*job).clone(),
                    s_grad: config.s_grad,
                    scale: crate::avoid::SceneFrame::new(
                        &fields::ContractiveSystem::attractor(skill),
                        &extent(shape),
                    )
                    .scale,
                    metrics: None,
                    error: Some(format!("{e:#}")),
                },
            };
            crate::files::write_atomic(&path, serde_json::to_string_pretty(&result)?.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
            done();
            Ok(result)
        })
        .collect()
}

/// Every result file under `dir/runs`, in identifier order (the merge of any set of shards).
pub fn collect_results(dir: &Path) -> Result<Vec<JobResult>> {
    let runs = dir.join("runs");
    let mut out = Vec::new();
    for entry in std::fs::read_dir(&runs).with_context(|| format!("reading {}", runs.display()))? {
        let path = entry?.path();
        if path.extension().is_some_and(|e| e == "json") {
            let text = std::fs::read_to_string(&path)?;
            out.push(
                serde_json::from_str::<JobResult>(&text)
                    .with_context(|| format!("parsing {}", path.display()))?,
            );
        }
    }
    out.sort_by(|a, b| a.id.cmp(&b.id));
    Ok(out)
}

/// `figures/metrics.svg`: the Table II means (GP, BP, MLP where present; single obstacles) as
/// grouped bars, one
/// panel per metric and one for the success rate ("sw": with the swept factor).
pub fn metrics_figure(results: &[JobResult], dir: &Path) -> Result<()> {
    let kinds: Vec<SdfKind> = [SdfKind::Gp, SdfKind::Bp, SdfKind::Mlp]
        .into_iter()
        .filter(|k| results.iter().any(|r| r.job.sdf == *k))
        .collect();
    // Short labels that fit under the bars.
    let categories: Vec<String> = TABLE_II
        .iter()
        .map(|v| match (v.method, v.swept) {
            (Method::Mm | Method::Arpf, _) => v.method.label().to_string(),
            (m, true) => format!("{} sw", m.label()),
            (m, false) => m.label().to_string(),
        })
        .collect();
    let series: Vec<String> = kinds.iter().map(|k| k.name().to_uppercase()).collect();
    let means: Vec<Vec<Option<Aggregate>>> = kinds
        .iter()
        .map(|k| {
            TABLE_II
                .iter()
                .map(|v| {
                    aggregate(results.iter().filter(|r| {
                        r.job.placement.second.is_none()
                            && r.job.variant == *v
                            && r.job.sdf == *k
                            && r.job.solver == SolverKind::Convex
                            && r.job.s_grad.is_none()
                    }))
                })
                .collect()
        })
        .collect();
    let panel = |title: &str, f: fn(&Aggregate) -> f64| {
        (
            title.to_string(),
            means
                .iter()
                .map(|row| row.iter().map(|a| a.as_ref().map_or(f64::NAN, f)).collect())
                .collect::<Vec<Vec<f64>>>(),
        )
    };
    let panels = [
        panel("MJ [scene units/s²]", |a| a.mj),
        panel("RFC [1/scene unit]", |a| a.rfc),
        panel("VM [rad]", |a| a.vm),
        panel("DTWD [scene units]", |a| a.dtwd),
        panel("D_min [scene units]", |a| a.dmin),
        panel("success [fraction]", |a| a.success),
    ];
    crate::plot::bars_svg(
        &dir.join("figures").join("metrics.svg"),
        &categories,
        &series,
        &panels,
    )
}

/// Means of the paper's metrics over a group of results, in scene units (the shape spans
/// [`SCENE_EXTENT`]): lengths divided by the frame's scale, curvatures multiplied by it,
/// accelerations divided by it; time in seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aggregate {
    /// Results in the group.
    pub count: usize,
    /// Of which failed to run (excluded from the means, counted as failures).
    pub errors: usize,
    /// Mean MJ (60), scene units per s².
    pub mj: f64,
    /// Mean RFC (31), 1 / scene unit.
    pub rfc: f64,
    /// Mean VM (32), radians.
    pub vm: f64,
    /// Mean DTWD (58), scene units.
    pub dtwd: f64,
    /// Mean D_min (59) by the ground truth, scene units.
    pub dmin: f64,
    /// Fraction collision-free and at the goal.
    pub success: f64,
    /// Fraction collision-free by the ground truth (whether or not at the goal): the safety
    /// part of success, apart from whether the skill reaches its goal at all.
    pub collision_free: f64,
    /// Fraction that did not reach their own equilibrium: at rest in front of the obstacle
    /// or still moving at the end of the horizon (stuck).
    pub stuck: f64,
    /// Fraction at rest at their own equilibrium, which is away from the goal (SDC's and DT's
    /// `ψ⁻¹(goal)` next to an obstacle near the goal).
    pub off_goal: f64,
    /// Fraction with at least one step at the speed limit.
    pub saturated: f64,
}

/// Running sums of one group of results: what [`Aggregate`] is computed from, and what a
/// committed many-shape result set keeps instead of every rollout (sums of different groups
/// merge exactly into the sums of their union, up to the order of floating-point additions).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Sums {
    /// Results.
    pub count: usize,
    /// Of which failed to run.
    pub errors: usize,
    /// Sum of MJ over the results that ran, scene units per s².
    pub mj: f64,
    /// Sum of RFC, 1 / scene unit.
    pub rfc: f64,
    /// Sum of VM, radians.
    pub vm: f64,
    /// Sum of DTWD, scene units.
    pub dtwd: f64,
    /// Sum of D_min, scene units.
    pub dmin: f64,
    /// Results collision-free and at the goal.
    pub success: usize,
    /// Results collision-free by the ground truth, at the goal or not.
    #[serde(default)]
    pub collision_free: usize,
    /// Results stuck (see [`Aggregate::stuck`]).
    pub stuck: usize,
    /// Results at rest off the goal (see [`Aggregate::off_goal`]).
    pub off_goal: usize,
    /// Results with a step at the speed limit.
    pub saturated: usize,
}

impl Sums {
    /// Adds one result (lengths to scene units by its frame's scale).
    pub fn add(&mut self, r: &JobResult) {
        self.count += 1;
        let Some(m) = &r.metrics else {
            self.errors += 1;
            return;
        };
        self.mj += m.mj / r.scale;
        self.rfc += m.rfc * r.scale;
        self.vm += m.vm;
        self.dtwd += m.dtwd / r.scale;
        self.dmin += m.dmin / r.scale;
        self.success += usize::from(r.success());
        self.collision_free += usize::from(m.collision_free);
        self.stuck += usize::from(m.stalled || (!m.converged && !m.reached_goal));
        self.off_goal += usize::from(m.converged && !m.reached_goal);
        self.saturated += usize::from(m.flags.get("saturated").is_some_and(|&n| n > 0));
    }

    /// Adds another group's sums.
    pub fn merge(&mut self, o: &Sums) {
        self.count += o.count;
        self.errors += o.errors;
        self.mj += o.mj;
        self.rfc += o.rfc;
        self.vm += o.vm;
        self.dtwd += o.dtwd;
        self.dmin += o.dmin;
        self.success += o.success;
        self.collision_free += o.collision_free;
        self.stuck += o.stuck;
        self.off_goal += o.off_goal;
        self.saturated += o.saturated;
    }

    /// The means (`None` for an empty group): metrics over the results that ran, rates over
    /// every result (one that failed to run counts as a failure).
    pub fn aggregate(&self) -> Option<Aggregate> {
        if self.count == 0 {
            return None;
        }
        let ran = (self.count - self.errors).max(1) as f64;
        let all = self.count as f64;
        Some(Aggregate {
            count: self.count,
            errors: self.errors,
            mj: self.mj / ran,
            rfc: self.rfc / ran,
            vm: self.vm / ran,
            dtwd: self.dtwd / ran,
            dmin: self.dmin / ran,
            success: self.success as f64 / all,
            collision_free: self.collision_free as f64 / all,
            stuck: self.stuck as f64 / all,
            off_goal: self.off_goal as f64 / all,
            saturated: self.saturated as f64 / all,
        })
    }
}

/// The means of `results` (`None` for an empty group).
pub fn aggregate<'a>(results: impl IntoIterator<Item = &'a JobResult>) -> Option<Aggregate> {
    let mut sums = Sums::default();
    for r in results {
        sums.add(r);
    }
    sums.aggregate()
}

/// The results of one shape, obstacle, method variant, field, solver and barrier gain, over
/// the obstacle's placements: the unit of the committed many-shape results
/// (`docs/benchmarks/lasa-all-groups.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Group {
    /// LASA shape.
    pub shape: String,
    /// Obstacle kind.
    pub obstacle: ObstacleKind,
    /// Method and swept factor.
    pub variant: Variant,
    /// Distance field.
    pub sdf: SdfKind,
    /// Flow solver.
    pub solver: SolverKind,
    /// Barrier gain; `None`: the method's default.
    pub s_grad: Option<f64>,
    /// Obstacles in the scene (2: the two-circle scene).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub obstacles: usize,
    /// The sums over the group's results.
    pub sums: Sums,
}

fn one() -> usize {
    1
}

fn is_one(n: &usize) -> bool {
    *n == 1
}

/// The results grouped by everything but the placement, in a fixed order (shape, obstacle,
/// method, swept, field, solver, gain).
pub fn group_results(results: &[JobResult]) -> Vec<Group> {
    type Key = (
        String,
        usize,
        ObstacleKind,
        Variant,
        SdfKind,
        SolverKind,
        Option<u64>,
    );
    let mut groups: BTreeMap<Key, Group> = BTreeMap::new();
    for r in results {
        let j = &r.job;
        let obstacles = 1 + usize::from(j.placement.second.is_some());
        let key = (
            j.shape.clone(),
            obstacles,
            j.placement.obstacle,
            j.variant,
            j.sdf,
            j.solver,
            j.s_grad.map(f64::to_bits),
        );
        groups
            .entry(key)
            .or_insert_with(|| Group {
                shape: j.shape.clone(),
                obstacle: j.placement.obstacle,
                variant: j.variant,
                sdf: j.sdf,
                solver: j.solver,
                s_grad: j.s_grad,
                obstacles,
                sums: Sums::default(),
            })
            .sums
            .add(r);
    }
    groups.into_values().collect()
}

/// The means over a set of groups (`None` if they hold no result).
pub fn aggregate_groups<'a>(groups: impl IntoIterator<Item = &'a Group>) -> Option<Aggregate> {
    let mut sums = Sums::default();
    for g in groups {
        sums.merge(&g.sums);
    }
    sums.aggregate()
}

/// The paper's Table II cells (GP, MLP, BP): MJ, RFC, VM, DTWD, D_min per row of [`TABLE_II`].
pub const PAPER_TABLE_II: [[[f64; 5]; 3]; 8] = [
    [
        [0.62e-4, 8.80, 0.57, 184.2, 0.31],
        [4.02e-4, 7.78, 0.61, 174.2, 0.34],
        [1.51e-4, 4.38, 0.74, 222.4, 0.31],
    ],
    [
        [0.62e-4, 3.75, 0.54, 127.8, 0.32],
        [3.37e-4, 6.96, 0.47, 129.9, 0.33],
        [1.16e-4, 4.14, 0.49, 134.8, 0.30],
    ],
    [
        [5.08e-4, 23.58, 0.20, 104.1, 0.35],
        [7.44e-4, 28.47, 0.20, 98.5, 0.37],
        [3.16e-4, 8.42, 0.10, 98.8, 0.34],
    ],
    [
        [3.93e-4, 21.26, 0.15, 99.9, 0.34],
        [6.33e-4, 27.79, 0.15, 97.7, 0.35],
        [2.12e-4, 7.71, 0.09, 95.4, 0.33],
    ],
    [
        [0.42e-4, 9.74, 0.42, 151.3, 0.40],
        [3.27e-4, 12.31, 0.34, 132.9, 0.41],
        [1.58e-4, 5.32, 0.42, 156.8, 0.37],
    ],
    [
        [0.52e-4, 8.34, 0.40, 143.4, 0.38],
        [2.67e-4, 8.95, 0.34, 132.9, 0.40],
        [1.10e-4, 5.67, 0.28, 147.9, 0.34],
    ],
    [
        [2.66e-4, 9.66, 0.45, 199.4, 0.34],
        [9.13e-4, 18.63, 0.42, 177.1, 0.35],
        [0.34e-4, 5.13, 0.62, 208.5, 0.33],
    ],
    [
        [0.15e-4, 8.08, 0.61, 146.6, 0.32],
        [2.00e-4, 22.13, 0.57, 135.1, 0.33],
        [0.02e-4, 6.72, 0.84, 198.3, 0.31],
    ],
];

/// The paper's Table I (GP): for `s_grad` 0.05, 0.1, 0.2 the rows SDDC_inv, SDDC_inv,swept,
/// SDC_inv, SDC_inv,swept with MJ, RFC, VM, DTWD, D_min.
pub const PAPER_TABLE_I: [(f64, [[f64; 5]; 4]); 3] = [
    (
        0.05,
        [
            [0.74e-4, 10.19, 0.49, 123.8, 0.28],
            [0.69e-4, 3.80, 0.42, 84.9, 0.29],
            [5.08e-4, 23.58, 0.20, 104.1, 0.35],
            [3.93e-4, 21.26, 0.15, 99.9, 0.34],
        ],
    ),
    (
        0.1,
        [
            [0.62e-4, 8.80, 0.57, 184.2, 0.31],
            [0.62e-4, 3.75, 0.54, 127.8, 0.32],
            [4.81e-4, 15.50, 0.26, 163.4, 0.42],
            [3.25e-4, 12.59, 0.20, 149.9, 0.41],
        ],
    ),
    (
        0.2,
        [
            [0.56e-4, 8.14, 0.69, 288.5, 0.34],
            [0.62e-4, 3.99, 0.70, 177.2, 0.35],
            [3.81e-4, 8.58, 0.36, 269.6, 0.53],
            [3.33e-4, 5.99, 0.29, 238.6, 0.52],
        ],
    ),
];

fn cell(ours: Option<f64>, paper: Option<f64>) -> String {
    let fmt = |v: f64| {
        if v != 0.0 && v.abs() < 0.01 {
            format!("{v:.2e}")
        } else {
            format!("{v:.2}")
        }
    };
    match (ours, paper) {
        (Some(o), Some(p)) => format!("{} ({})", fmt(o), fmt(p)),
        (Some(o), None) => fmt(o),
        (None, Some(p)) => format!("– ({})", fmt(p)),
        (None, None) => "–".into(),
    }
}

/// The group size, with the jobs that could not run.
fn count_cell(a: &Aggregate) -> String {
    if a.errors > 0 {
        format!("{} ({} failed to run)", a.count, a.errors)
    } else {
        a.count.to_string()
    }
}

fn metrics_of(a: &Aggregate) -> [f64; 5] {
    [a.mj, a.rfc, a.vm, a.dtwd, a.dmin]
}

/// The Markdown tables of a set of results (see [`tables_from_groups`]).
pub fn tables_markdown(results: &[JobResult]) -> String {
    tables_from_groups(&group_results(results))
}

/// The Markdown tables of a set of result groups: Table II (every row × field kind, Convex,
/// default `s_grad`), Table I (the SDT rows on GP over `s_grad`), the flow solvers where more
/// than Convex ran, the per-obstacle success and stuck fractions (the arc's failure) and, over
/// several shapes, the success per shape; each cell "ours (paper)".
pub fn tables_from_groups(groups_in: &[Group]) -> String {
    let mut md = String::new();
    // The paper's tables are over single obstacles; the two-circle scene has its own.
    let single: Vec<&Group> = groups_in.iter().filter(|g| g.obstacles == 1).collect();
    let all = &single[..];
    let groups = |variant: Variant, sdf: SdfKind, s_grad: Option<f64>| {
        all.iter().copied().filter(move |g| {
            g.variant == variant
                && g.sdf == sdf
                && g.solver == SolverKind::Convex
                && g.s_grad == s_grad
        })
    };
    let count: usize = groups_in.iter().map(|g| g.sums.count).sum();
    let shapes: std::collections::BTreeSet<&str> =
        groups_in.iter().map(|g| g.shape.as_str()).collect();
    let shape_count = shapes.len();
    md.push_str(&format!(
        "{count} rollouts over {shape_count} shape(s) ({}). Cells: ours (paper). Ours in scene units, the \
         shape spanning {SCENE_EXTENT} (decision 0009): DTWD and D_min in scene units, RFC in \
         1/scene unit, MJ in scene units/s² (second derivatives). The paper's are in its own \
         normalised units (its MJ evidently per squared sample interval): compare rankings and \
         ratios, not absolute values. Success: collision-free by the exact obstacle and at the \
         goal (1 % of the extent); collision-free: by the exact obstacle, at the goal or not; \
         stuck: not at rest at the method's own equilibrium by the end \
         of the horizon (in front of the obstacle, or still moving); off goal: at rest at its \
         equilibrium, which is not the goal; saturated: at least one step at the speed limit.\n\n",
        shapes.iter().copied().collect::<Vec<_>>().join(", ")
    ));
    md.push_str("## Table II: methods × distance fields (Convex flow, default s_grad)\n\n");
    let kinds = [SdfKind::Gp, SdfKind::Mlp, SdfKind::Bp];
    md.push_str(
        "| method | field | n | MJ | RFC | VM | DTWD | D_min | success | collision-free | stuck | off goal | saturated |\n",
    );
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    // One line: label, field, count, the five metrics with the paper's values, the rates.
    let row_line = |variant: Variant, kind: SdfKind, paper: Option<[f64; 5]>| {
        let ours = aggregate_groups(groups(variant, kind, None));
        let values = ours.as_ref().map(metrics_of);
        let mut line = format!(
            "| {} | {} | {} |",
            variant.label(),
            kind.name(),
            ours.as_ref().map_or("0".into(), count_cell)
        );
        for i in 0..5 {
            line.push_str(&format!(
                " {} |",
                cell(values.map(|v| v[i]), paper.map(|p| p[i]))
            ));
        }
        let pct = |f: fn(&Aggregate) -> f64| {
            ours.as_ref()
                .map_or("–".into(), |a| format!("{:.1} %", 100.0 * f(a)))
        };
        line.push_str(&format!(
            " {} | {} | {} | {} | {} |\n",
            pct(|a| a.success),
            pct(|a| a.collision_free),
            pct(|a| a.stuck),
            pct(|a| a.off_goal),
            pct(|a| a.saturated),
        ));
        (line, ours.is_some())
    };
    for (row, variant) in TABLE_II.iter().enumerate() {
        for (col, kind) in kinds.iter().enumerate() {
            // A field kind that ran for no method at all has no rows.
            if all.iter().any(|g| g.sdf == *kind) {
                md.push_str(&row_line(*variant, *kind, Some(PAPER_TABLE_II[row][col])).0);
            }
        }
    }
    // DT on the Hilbert map (the paper has no such row), where it ran.
    let dt = Variant {
        method: Method::Dt,
        swept: false,
        support: false,
    };
    if let (line, true) = row_line(dt, SdfKind::Hm, None) {
        md.push_str(&line);
    }
    // The compact-support rows (not in the paper), where they ran.
    for variant in SUPPORT_ROWS {
        for kind in kinds {
            if let (line, true) = row_line(variant, kind, None) {
                md.push_str(&line);
            }
        }
    }
    // Table I where the gains were swept.
    if all.iter().any(|g| g.s_grad.is_some()) {
        md.push_str("\n## Table I: s_grad (GP, Convex)\n\n");
        md.push_str("| s_grad | method | n | MJ | RFC | VM | DTWD | D_min | success |\n");
        md.push_str("|---|---|---|---|---|---|---|---|---|\n");
        for (s, rows) in PAPER_TABLE_I {
            for (i, variant) in TABLE_II[..4].iter().enumerate() {
                // The method's default gain is stored as `None`.
                let default = if variant.method == Method::Sddc {
                    0.05
                } else {
                    0.1
                };
                let key = if (s - default).abs() < 1e-12 {
                    None
                } else {
                    Some(s)
                };
                let ours = aggregate_groups(groups(*variant, SdfKind::Gp, key));
                let values = ours.as_ref().map(metrics_of);
                let mut line = format!(
                    "| {s} | {} | {} |",
                    variant.label(),
                    ours.as_ref().map_or("0".into(), count_cell)
                );
                for (k, p) in rows[i].iter().enumerate() {
                    line.push_str(&format!(" {} |", cell(values.map(|v| v[k]), Some(*p))));
                }
                line.push_str(&format!(
                    " {} |\n",
                    ours.as_ref()
                        .map_or("–".into(), |a| format!("{:.1} %", 100.0 * a.success))
                ));
                md.push_str(&line);
            }
        }
    }
    // The flow solvers, where other ones than Convex ran.
    let solvers: Vec<SolverKind> = [SolverKind::Convex, SolverKind::Euler, SolverKind::Rk4]
        .into_iter()
        .filter(|s| all.iter().any(|g| g.solver == *s))
        .collect();
    if solvers.len() > 1 {
        md.push_str("\n## Flow solvers (GP, default s_grad, 10 steps for Euler and RK4)\n\n");
        md.push_str(
            "| method | solver | n | MJ | RFC | VM | DTWD | D_min | success | stuck | saturated |\n",
        );
        md.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
        for variant in &TABLE_II[..6] {
            for &solver in &solvers {
                let a = aggregate_groups(all.iter().copied().filter(|g| {
                    g.variant == *variant
                        && g.sdf == SdfKind::Gp
                        && g.solver == solver
                        && g.s_grad.is_none()
                }));
                if let Some(a) = a {
                    md.push_str(&format!(
                        "| {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} % | {:.1} % | {:.1} % |\n",
                        variant.label(),
                        solver.name(),
                        count_cell(&a),
                        a.mj,
                        a.rfc,
                        a.vm,
                        a.dtwd,
                        a.dmin,
                        100.0 * a.success,
                        100.0 * a.stuck,
                        100.0 * a.saturated
                    ));
                }
            }
        }
    }
    md.push_str(
        "\n## Per obstacle (GP, Convex, default s_grad): success, stuck, at an equilibrium off the goal\n\n",
    );
    md.push_str("| method | circle | box | triangle | arc |\n|---|---|---|---|---|\n");
    let ran = |v: &Variant| all.iter().any(|g| g.variant == *v && g.sdf == SdfKind::Gp);
    for variant in TABLE_II
        .into_iter()
        .chain(SUPPORT_ROWS.into_iter().filter(ran))
    {
        let mut line = format!("| {} |", variant.label());
        for kind in crate::obstacles::ALL_OBSTACLES {
            let a =
                aggregate_groups(groups(variant, SdfKind::Gp, None).filter(|g| g.obstacle == kind));
            line.push_str(&match a {
                Some(a) => format!(
                    " {:.0} % ok, {:.0} % stuck, {:.0} % off goal |",
                    100.0 * a.success,
                    100.0 * a.stuck,
                    100.0 * a.off_goal
                ),
                None => " – |".into(),
            });
        }
        md.push_str(&line);
        md.push('\n');
    }
    let two: Vec<&Group> = groups_in.iter().filter(|g| g.obstacles == 2).collect();
    if !two.is_empty() {
        let on: std::collections::BTreeSet<&str> = two.iter().map(|g| g.shape.as_str()).collect();
        md.push_str(&format!(
            "\n## Two circles (Fig. 14; Convex, default s_grad) on {}\n\n",
            on.into_iter().collect::<Vec<_>>().join(", ")
        ));
        md.push_str(
            "| method | field | n | VM | DTWD | D_min | success | collision-free | stuck | saturated |\n",
        );
        md.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
        for kind in [SdfKind::Gp, SdfKind::Mlp, SdfKind::Bp, SdfKind::Hm] {
            for variant in TABLE_II {
                let a = aggregate_groups(two.iter().copied().filter(|g| {
                    g.variant == variant
                        && g.sdf == kind
                        && g.solver == SolverKind::Convex
                        && g.s_grad.is_none()
                }));
                if let Some(a) = a {
                    md.push_str(&format!(
                        "| {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.1} % | {:.1} % | {:.1} % | {:.1} % |\n",
                        variant.label(),
                        kind.name(),
                        count_cell(&a),
                        a.vm,
                        a.dtwd,
                        a.dmin,
                        100.0 * a.success,
                        100.0 * a.collision_free,
                        100.0 * a.stuck,
                        100.0 * a.saturated
                    ));
                }
            }
        }
    }
    if shape_count > 1 {
        md.push_str(
            "\n## Per shape (GP, Convex, default s_grad, all obstacles): success (collision-free, stuck)\n\n",
        );
        md.push_str("| shape | n |");
        for v in TABLE_II {
            md.push_str(&format!(" {} |", v.label()));
        }
        md.push_str("\n|---|---|");
        md.push_str(&"---|".repeat(TABLE_II.len()));
        md.push('\n');
        for shape in &shapes {
            let of = |v: Variant| {
                aggregate_groups(groups(v, SdfKind::Gp, None).filter(|g| g.shape == *shape))
            };
            let n = of(TABLE_II[0]).map_or(0, |a| a.count);
            let mut line = format!("| {shape} | {n} |");
            for v in TABLE_II {
                line.push_str(&match of(v) {
                    Some(a) => format!(
                        " {:.0} % ({:.0} %, {:.0} %) |",
                        100.0 * a.success,
                        100.0 * a.collision_free,
                        100.0 * a.stuck
                    ),
                    None => " – |".into(),
                });
            }
            md.push_str(&line);
            md.push('\n');
        }
    }
    md
}
