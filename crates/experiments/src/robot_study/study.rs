//! The study's plan and its runner: jobs (task × method × attached × placement), one result
//! file each (`runs/<id>.json`, atomic), so an interrupted run resumes and shards merge.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context, Result};
use fields::VectorField;
use kinematics_panda::{ARM_JOINTS, Panda};
use nalgebra::Point3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use workcell::WristCamera;

use formats::scan_log::ScanLog;

use super::log::RolloutLogger;
use super::{
    Method, Placement, Robot, RobotField, Rollout, RolloutSpec, Solver, Stage, Task, TrackerKind,
    run, violations,
};
use crate::bench::Shard;

/// Decimation of the wrist camera's 848 × 480 image in the study (212 × 120: a 4 ms frame).
pub const DECIMATION: usize = 4;

/// One rollout of the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Job {
    /// The rollout's settings.
    pub spec: RolloutSpec,
    /// The stack of cups (`None`: the kitchen alone).
    pub placement: Option<usize>,
}

impl Job {
    /// The identifier (file name of its result): method, field (where it is not the robot
    /// field), solver, support (where there is one), the tapered fallback (where it is on),
    /// cloud, attachment, tracker, placement.
    pub fn id(&self, task: &str) -> String {
        let s = &self.spec;
        format!(
            "{task}-{}{}-{}{}{}-{}-{}-{}-{}",
            s.method.name(),
            match s.field {
                RobotField::Rdf => String::new(),
                f => format!("-{}", f.name()),
            },
            s.solver.name(),
            if s.support { "-support" } else { "" },
            if s.tapered_fallback { "-tapered" } else { "" },
            match (s.exact_cloud, s.nearest_first) {
                (false, false) => "every",
                (false, true) => "nearest",
                (true, false) => "exact",
                (true, true) => "exact-nearest",
            },
            if s.attached { "held" } else { "bare" },
            match s.tracker {
                TrackerKind::Ideal => "ideal",
                TrackerKind::Impedance => "impedance",
            },
            self.placement
                .map_or("free".to_string(), |p| format!("p{p:02}"))
        )
    }
}

/// A rollout's result: what `results.json` holds per rollout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RolloutResult {
    /// The task (a skill or a chain).
    pub task: String,
    /// The skill.
    pub skill: String,
    /// The job.
    pub job: Job,
    /// Its identifier.
    pub id: String,
    /// `skill`, `sdc`, `sddc`.
    pub method: Method,
    /// The distance field of the avoidance (`rdf`, `cdf`).
    pub field: String,
    /// The flow's solver.
    pub solver: Solver,
    /// The cloud (`camera`, or `exact`: surface-sampled).
    pub cloud: String,
    /// The stack of cups, if any.
    pub placement: Option<Placement>,
    /// At the goal before the time limit, with `Γ_true > 0` throughout.
    pub success: bool,
    /// `Γ_true > 0` at every tracker sample.
    pub collision_free: bool,
    /// At the goal (1 cm, 5°) before the time limit.
    pub reached: bool,
    /// The smallest `Γ_true` (m).
    pub d_min_true: f64,
    /// The TCP's distance from the goal at the end (m).
    pub goal_error_m: f64,
    /// Its angle (rad).
    pub goal_error_rad: f64,
    /// The rollout's duration (s).
    pub duration_s: f64,
    /// DTWD (58) of the TCP path against the skill alone without obstacles, per point of the
    /// two paths (m).
    pub dtwd_base_m: Option<f64>,
    /// The same against the first demonstration's TCP path (m).
    pub dtwd_demo_m: f64,
    /// RFC (31) of the TCP trajectory against the skill alone's without obstacles (1/m).
    pub rfc: Option<f64>,
    /// MJ (60) of the TCP trajectory against the skill alone's (m/s², as printed).
    pub mj: Option<f64>,
    /// VM (32) in joint space over the cycles (rad).
    pub vm: Option<f64>,
    /// Tracker samples with a joint beyond its limit.
    pub limit_samples: usize,
    /// Tracker samples with a joint faster than its URDF limit.
    pub speed_samples: usize,
    /// Robot points the camera filter let into the map, over every frame.
    pub robot_points_kept: usize,
    /// Points in the map at the end.
    pub map_points: usize,
    /// Cycles in which a step fell back (inside the barrier, ill-conditioned, folded).
    pub fallback_cycles: usize,
    /// Why the rollout stopped early, if it did.
    pub error: Option<String>,
    /// A chain's rollout that started each skill on an empty map (results of single skills,
    /// and from before it was a choice, have `false`).
    #[serde(default)]
    pub fresh_map: bool,
    /// What a body the hand turned did (OPEN DOOR's door; results before it read `None`).
    #[serde(default)]
    pub followed: Option<super::Followed>,
}

/// Everything a task's rollouts share.
pub struct TaskSetup<'a, F> {
    /// The task's name.
    pub task: &'a str,
    /// The skill's file stem.
    pub skill_name: &'a str,
    /// The robot.
    pub robot: &'a Robot<'a>,
    /// The kitchen.
    pub kitchen: &'a scene::Scene,
    /// The skill's script.
    pub script: &'a scene::SkillScript,
    /// The skill.
    pub skill: &'a F,
    /// Start, goal, time limit, seed.
    pub task_spec: Task,
    /// The stacks of cups.
    pub placements: &'a [Placement],
    /// The first demonstration's TCP path.
    pub demo_path: &'a [Point3<f64>],
    /// The skill alone without obstacles, executed (for DTWD), if run already.
    pub base_path: Option<&'a [Point3<f64>]>,
    /// Its TCP trajectory (for RFC and MJ).
    pub base_trajectory: Option<&'a fields::Trajectory>,
}

/// DTWD (58) per point of the two paths (m).
pub fn dtwd_per_point(a: &[Point3<f64>], b: &[Point3<f64>]) -> Result<f64> {
    let to = |p: &[Point3<f64>]| {
        fields::Samples::from_vectors(&p.iter().map(|x| x.coords).collect::<Vec<_>>())
    };
    let d = metrics::dtwd(&to(a)?, &to(b)?)?;
    Ok(d / (a.len() + b.len()) as f64)
}

/// The camera of the study: the D435 on the wrist, decimated by [`DECIMATION`], noise on,
/// seeded.
pub fn camera(panda: &Panda, seed: u64) -> Result<WristCamera> {
    let mut camera = WristCamera::d435(panda, seed)?;
    camera.camera.intrinsics = scene::Intrinsics::d435().decimated(DECIMATION)?;
    Ok(camera)
}

/// Which rollouts get an MCAP log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Logs {
    /// Every rollout.
    All,
    /// Those without obstacles, those of placement 0, and the failures of the avoidance with
    /// the held object's field (the failures the study does not expect).
    Some,
    /// None.
    None,
}

impl Logs {
    /// Whether `result` gets a log.
    pub fn wants(self, result: &RolloutResult) -> bool {
        match self {
            Logs::All => true,
            Logs::None => false,
            Logs::Some => {
                result.job.placement.is_none_or(|p| p == 0)
                    || (!result.success
                        && result.job.spec.attached
                        && result.method != Method::Skill)
            }
        }
    }
}

/// Runs one job of `setup`: its result, the rollout and its log.
pub fn run_job<F: VectorField<ARM_JOINTS> + Sync>(
    setup: &TaskSetup<'_, F>,
    job: &Job,
) -> Result<(RolloutResult, Rollout, ScanLog)> {
    let robot = setup.robot;
    let placement = job
        .placement
        .map(|i| {
            setup
                .placements
                .get(i)
                .copied()
                .with_context(|| format!("no placement {i}"))
        })
        .transpose()?;
    let extra: Vec<scene::BodySpec> = placement.iter().map(Placement::body).collect();
    let stage = Stage::new(robot, setup.kitchen, setup.script, &extra)?;
    let camera = camera(robot.panda, setup.task_spec.seed)?;
    let view = camera.self_view(robot.panda, &stage.hulls)?;
    let mut logger = RolloutLogger::new(robot.panda, stage.robot_field(job.spec.attached));
    let rollout = run(
        robot,
        &stage,
        &camera,
        &view,
        setup.skill,
        &setup.task_spec,
        &job.spec,
        &mut |v| logger.observe(v),
    )?;
    let id = job.id(setup.task);
    let result = score(
        robot.panda,
        &Scoring {
            task: setup.task,
            skill: setup.skill_name,
            id: &id,
            job,
            placement,
            demo_path: setup.demo_path,
            base_path: setup.base_path,
            base_trajectory: setup.base_trajectory,
            fresh_map: false,
        },
        &rollout,
    )?;
    let log = finish_log(
        logger,
        robot,
        &stage,
        &rollout,
        &result,
        setup.demo_path,
        setup.base_path,
    )?;
    Ok((result, rollout, log))
}

/// What a rollout's result is scored against.
pub(super) struct Scoring<'a> {
    /// The task (a skill or a chain).
    pub task: &'a str,
    /// The skill.
    pub skill: &'a str,
    /// The result's identifier.
    pub id: &'a str,
    /// The job.
    pub job: &'a Job,
    /// The stack of cups.
    pub placement: Option<Placement>,
    /// The demonstration's TCP path.
    pub demo_path: &'a [Point3<f64>],
    /// The skill alone without obstacles, executed (for DTWD).
    pub base_path: Option<&'a [Point3<f64>]>,
    /// Its TCP trajectory (for RFC and MJ).
    pub base_trajectory: Option<&'a fields::Trajectory>,
    /// A chain's rollout whose skills each started on an empty map.
    pub fresh_map: bool,
}

/// The result of `rollout`: its success, the truth's clearance, the path's measures against
/// the demonstration and the base, the violations and the loop's counts.
pub(super) fn score(
    panda: &Panda,
    scoring: &Scoring<'_>,
    rollout: &Rollout,
) -> Result<RolloutResult> {
    let job = scoring.job;
    let path = rollout.tcp_path(panda)?;
    // The TCP's trajectory once, for RFC and MJ (only against a base to compare with).
    let trajectory = match scoring.base_trajectory {
        Some(_) => Some(rollout.tcp_trajectory(panda)?),
        None => None,
    };
    let d_min_true = rollout.d_min_true();
    let (limit_samples, speed_samples) = violations(panda, &rollout.samples);
    let fallback_cycles = rollout
        .cycles
        .iter()
        .filter(|c| {
            c.flags.iter().any(|f| {
                matches!(
                    f.as_str(),
                    "inside_barrier" | "ill_conditioned" | "folded" | "flow_reached_barrier"
                )
            })
        })
        .count();
    let collision_free = d_min_true > 0.0;
    Ok(RolloutResult {
        task: scoring.task.to_string(),
        skill: scoring.skill.to_string(),
        job: *job,
        id: scoring.id.to_string(),
        method: job.spec.method,
        field: job.spec.field.name().into(),
        solver: job.spec.solver,
        cloud: if job.spec.exact_cloud {
            "exact".into()
        } else {
            "camera".into()
        },
        placement: scoring.placement,
        success: rollout.reached && collision_free && rollout.stopped.is_none(),
        collision_free,
        reached: rollout.reached,
        d_min_true,
        goal_error_m: rollout.goal_error_m,
        goal_error_rad: rollout.goal_error_rad,
        duration_s: rollout.samples.last().map_or(0.0, |s| s.t),
        dtwd_base_m: scoring
            .base_path
            .map(|b| dtwd_per_point(b, &path))
            .transpose()?,
        dtwd_demo_m: dtwd_per_point(scoring.demo_path, &path)?,
        rfc: scoring
            .base_trajectory
            .zip(trajectory.as_ref())
            .and_then(|(b, t)| metrics::rfc(b, t, &metrics::CurvatureConfig::default()).ok()),
        mj: scoring
            .base_trajectory
            .zip(trajectory.as_ref())
            .and_then(|(b, t)| metrics::mj(b, t).ok()),
        vm: rollout.vm().ok(),
        limit_samples,
        speed_samples,
        robot_points_kept: rollout.cycles.iter().map(|c| c.robot_kept).sum(),
        map_points: rollout.cycles.last().map_or(0, |c| c.map_points),
        fallback_cycles,
        error: rollout.stopped.clone(),
        fresh_map: scoring.fresh_map,
        followed: rollout.followed,
    })
}

/// The Foxglove log of `rollout` on `stage`, its metadata from its `result` (task, skill,
/// rollout, success, `D_min true`), with the demonstration's path and the planned one.
pub(super) fn finish_log(
    logger: RolloutLogger<'_>,
    robot: &Robot,
    stage: &Stage,
    rollout: &Rollout,
    result: &RolloutResult,
    demo_path: &[Point3<f64>],
    planned: Option<&[Point3<f64>]>,
) -> Result<ScanLog> {
    let metadata = [
        ("task", result.task.clone()),
        ("skill", result.skill.clone()),
        ("rollout", result.id.clone()),
        ("success", result.success.to_string()),
        ("d_min_true", result.d_min_true.to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    logger.finish(stage, robot.meshes, rollout, metadata, demo_path, planned)
}

/// The result file of a job.
pub fn result_path(dir: &Path, id: &str) -> PathBuf {
    dir.join("runs").join(format!("{id}.json"))
}

/// The TCP paths of chosen rollouts, kept as a run executes them, so that a figure drawn
/// after the run needs to rerun only the rollouts the run reloaded.
#[derive(Debug, Default)]
pub struct KeptPaths {
    wanted: BTreeSet<String>,
    paths: Mutex<BTreeMap<String, Vec<Point3<f64>>>>,
}

impl KeptPaths {
    /// Keeps the paths of the rollouts (or chains) with the identifiers `ids`.
    pub fn new(ids: impl IntoIterator<Item = String>) -> Self {
        Self {
            wanted: ids.into_iter().collect(),
            paths: Mutex::default(),
        }
    }

    /// Whether the path of `id` is wanted.
    pub fn wants(&self, id: &str) -> bool {
        self.wanted.contains(id)
    }

    /// Keeps `rollout`'s TCP path as `id`'s, if it is wanted.
    pub fn offer(&self, id: &str, panda: &Panda, rollout: &Rollout) -> Result<()> {
        if self.wants(id) {
            let path = rollout.tcp_path(panda)?;
            self.paths
                .lock()
                .map_err(|_| anyhow::anyhow!("a thread keeping a path panicked"))?
                .insert(id.to_string(), path);
        }
        Ok(())
    }

    /// The path kept as `id`'s, taken out (`None`: not wanted, or reloaded rather than run).
    pub fn take(&self, id: &str) -> Option<Vec<Point3<f64>>> {
        self.paths.lock().ok()?.remove(id)
    }
}

/// Runs (or reloads, where its result file exists and is this job's) this shard's jobs of
/// `setup` in parallel, writing `logs/<id>.mcap` for those `logs` wants and keeping the TCP
/// paths `keep` wants of those it runs; `done` after each. A job that cannot run is an error
/// of the run.
pub fn run_jobs<F: VectorField<ARM_JOINTS> + Sync>(
    setup: &TaskSetup<'_, F>,
    jobs: &[Job],
    shard: Shard,
    dir: &Path,
    logs: Logs,
    keep: &KeptPaths,
    done: &(dyn Fn(&RolloutResult) + Sync),
) -> Result<Vec<RolloutResult>> {
    resumable(
        jobs,
        shard,
        dir,
        &|job| job.id(setup.task),
        &|job, r: &RolloutResult| r.job == *job && r.task == setup.task,
        &|job, id| {
            let (result, rollout, log) =
                run_job(setup, job).with_context(|| format!("rollout {id}"))?;
            keep.offer(id, setup.robot.panda, &rollout)?;
            let wanted = if logs.wants(&result) {
                vec![(id.to_string(), log)]
            } else {
                Vec::new()
            };
            Ok((result, wanted))
        },
        done,
    )
}

/// Runs this shard's `jobs` in parallel, each once: a job whose result file
/// `runs/<id>.json` exists and `is_its` is reloaded; any other is `run` (its result and the
/// logs to write, `(id, log)`), its logs written to `logs/<id>.mcap` and its result
/// atomically to its file; `done` after each.
#[allow(clippy::type_complexity)]
pub(super) fn resumable<J: Sync, R: Serialize + serde::de::DeserializeOwned + Send>(
    jobs: &[J],
    shard: Shard,
    dir: &Path,
    id_of: &(dyn Fn(&J) -> String + Sync),
    is_its: &(dyn Fn(&J, &R) -> bool + Sync),
    run: &(dyn Fn(&J, &str) -> Result<(R, Vec<(String, ScanLog)>)> + Sync),
    done: &(dyn Fn(&R) + Sync),
) -> Result<Vec<R>> {
    let mine: Vec<&J> = jobs
        .iter()
        .enumerate()
        .filter(|(k, _)| shard.owns(*k))
        .map(|(_, j)| j)
        .collect();
    mine.par_iter()
        .map(|job| {
            let id = id_of(job);
            let path = result_path(dir, &id);
            if let Ok(text) = std::fs::read_to_string(&path)
                && let Ok(r) = serde_json::from_str::<R>(&text)
                && is_its(job, &r)
            {
                done(&r);
                return Ok(r);
            }
            let (result, wanted) = run(job, &id)?;
            for (log_id, log) in wanted {
                let bytes = formats::scan_log::encode_scan(&log)
                    .with_context(|| format!("encoding the log of {log_id}"))?;
                let path = dir.join("logs").join(format!("{log_id}.mcap"));
                crate::files::write_atomic(&path, &bytes)
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            crate::files::write_atomic(&path, serde_json::to_string_pretty(&result)?.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
            done(&result);
            Ok(result)
        })
        .collect()
}
