//! A task as a chain of skills (issue 24; decision 0023): each skill starts where the one
//! before left the arm, the stacks of cups stay where they are, and the map the camera has
//! built is kept across the hand-offs (or, as an ablation, started afresh at each).

use std::path::Path;

use anyhow::{Context, Result, bail};
use fields::VectorField;
use kinematics_panda::ARM_JOINTS;
use nalgebra::Point3;
use scene::{CloudMap, PosedScene, Scene, SkillScript, VOXEL};
use serde::{Deserialize, Serialize};

use formats::scan_log::ScanLog;

use super::log::RolloutLogger;
use super::study::{Scoring, finish_log, resumable, score};
use super::{
    Follow, Job, KeptPaths, Logs, Placement, Q, Robot, Rollout, RolloutResult, Stage, Task, camera,
    run_on,
};
use crate::bench::Shard;

/// One skill of a chain.
pub struct Segment<'a> {
    /// Its name in the results (`place-plate`, `reach`, `place-cup`).
    pub name: String,
    /// The script its stage is built from: the kitchen's state, what is held, removed and
    /// touched while it runs.
    pub script: SkillScript,
    /// The skill.
    pub skill: &'a (dyn VectorField<ARM_JOINTS> + Sync),
    /// Its goal (the skill's attractor).
    pub goal: Q,
    /// Its time limit (s).
    pub time_limit: f64,
    /// The TCP path it is compared with (its first demonstration's).
    pub demo_path: Vec<Point3<f64>>,
    /// The hinged body the hand turns during it (OPEN DOOR's door), if any.
    pub follow: Option<Follow>,
    /// Bodies the hand-off before it moved (the door pushed open, a rack pulled out): the
    /// kept map forgets its points within a voxel of where earlier skills had them, unless
    /// they are also that near where the body is now (decision 0023).
    pub forget: Vec<String>,
    /// The job's stack stands during it (`false`: it is put in place at a later hand-off).
    pub stacked: bool,
}

/// A chain of skills and what its rollouts share.
pub struct Chain<'a> {
    /// The chain's name (the task of its results).
    pub name: &'a str,
    /// The robot.
    pub robot: &'a Robot<'a>,
    /// The kitchen.
    pub kitchen: &'a Scene,
    /// The skills in order.
    pub segments: Vec<Segment<'a>>,
    /// Where the first starts.
    pub start: Q,
    /// Seed of the camera's noise (segment `k` uses `seed + k`).
    pub seed: u64,
    /// The stacks of cups.
    pub placements: &'a [Placement],
}

impl Chain<'_> {
    /// The chain's skills by name, in order (`"a → b"`): the skill of the chain's own result,
    /// by which a reloaded result is known to be of this chain and not of an earlier one
    /// with other skills under the same name.
    pub fn skills(&self) -> String {
        self.segments
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>()
            .join(" → ")
    }
}

/// One rollout of a chain: a job and whether the map is kept across the hand-offs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChainJob {
    /// The settings every segment runs with, and the stack.
    pub job: Job,
    /// The map the camera built is kept from one skill to the next (`false`: each starts on
    /// an empty map).
    pub keep_map: bool,
}

impl ChainJob {
    /// The identifier: the job's, with `-fresh-map` where the map is not kept.
    pub fn id(&self, chain: &str) -> String {
        let id = self.job.id(chain);
        if self.keep_map {
            id
        } else {
            format!("{id}-fresh-map")
        }
    }
}

/// What a chain's rollout gave: the chain as one rollout, and each skill's own result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChainResult {
    /// The chain's job.
    pub chain_job: ChainJob,
    /// The chain as one rollout (task: the chain's name): a success when every skill reached
    /// its goal with `Γ_true > 0` throughout.
    pub chain: RolloutResult,
    /// Each skill that ran (task `<chain> · <k> <skill>`); the chain stops at the first that
    /// does not reach its goal, as the next could not start.
    pub segments: Vec<RolloutResult>,
}

/// The task name of a chain's segment `k` (from 1).
pub fn segment_task(chain: &str, k: usize, name: &str) -> String {
    format!("{chain} · {k} {name}")
}

/// The rollouts of one chain job joined: samples and cycles on one clock (each segment's
/// start dropped after the first, where it repeats the end before it), reached only if
/// every segment reached and all ran.
pub fn join(rollouts: &[Rollout], all_ran: bool) -> Rollout {
    let mut out = Rollout {
        samples: Vec::new(),
        cycles: Vec::new(),
        reached: all_ran && rollouts.iter().all(|r| r.reached),
        goal_error_m: rollouts.last().map_or(f64::INFINITY, |r| r.goal_error_m),
        goal_error_rad: rollouts.last().map_or(f64::INFINITY, |r| r.goal_error_rad),
        stopped: rollouts.iter().find_map(|r| r.stopped.clone()),
        timings: Vec::new(),
        followed: None,
    };
    let mut offset = 0.0;
    for (k, r) in rollouts.iter().enumerate() {
        let skip = usize::from(k > 0);
        out.samples
            .extend(r.samples.iter().skip(skip).map(|s| super::Sample {
                t: s.t + offset,
                ..*s
            }));
        out.cycles.extend(r.cycles.iter().map(|c| super::Cycle {
            t: c.t + offset,
            ..c.clone()
        }));
        out.timings.extend(r.timings.iter().copied());
        offset += r.duration();
    }
    out
}

/// One chain job's run: its results, each segment's rollout, and the logs wanted.
pub struct ChainRun {
    /// The results.
    pub result: ChainResult,
    /// The rollout of each segment that ran.
    pub rollouts: Vec<Rollout>,
    /// `(id, log)` of the segments the choice of logs wants.
    pub logs: Vec<(String, ScanLog)>,
}

/// Runs one chain job: each segment on its own stage (the stack added) from where the one
/// before ended, at rest (the gripper acts between skills), on the map kept or fresh.
pub fn run_chain(chain: &Chain<'_>, chain_job: &ChainJob, logs: Logs) -> Result<ChainRun> {
    let robot = chain.robot;
    let panda = robot.panda;
    let job = &chain_job.job;
    if chain.segments.is_empty() {
        bail!("the chain {} has no skills", chain.name);
    }
    let placement = job
        .placement
        .map(|i| {
            chain
                .placements
                .get(i)
                .copied()
                .with_context(|| format!("no placement {i}"))
        })
        .transpose()?;
    let extra: Vec<scene::BodySpec> = placement.iter().map(Placement::body).collect();
    let id = chain_job.id(chain.name);
    let mut map = CloudMap::new(VOXEL).context("the voxel size")?;
    let mut q = chain.start;
    let mut rollouts = Vec::new();
    let mut segments = Vec::new();
    let mut out_logs = Vec::new();
    // The kitchens the earlier skills saw, as they left them.
    let mut seen: Vec<(Scene, PosedScene)> = Vec::new();
    for (k, seg) in chain.segments.iter().enumerate() {
        if k > 0 && !chain_job.keep_map {
            map = CloudMap::new(VOXEL).context("the voxel size")?;
        }
        let here: &[scene::BodySpec] = if seg.stacked { &extra } else { &[] };
        let mut stage = Stage::new(robot, chain.kitchen, &seg.script, here)
            .with_context(|| format!("the stage of {}", seg.name))?;
        if let Some(f) = &seg.follow {
            stage = stage.with_follow(f.clone())?;
        }
        if !seg.forget.is_empty() {
            forget_moved(&mut map, &seg.forget, &seen, (&stage.scene, &stage.posed));
        }
        seen.push((stage.scene.clone(), stage.posed.clone()));
        let seed = chain.seed.wrapping_add(k as u64);
        let camera = camera(panda, seed)?;
        let view = camera.self_view(panda, &stage.hulls)?;
        let task = Task {
            start: q,
            goal: seg.goal,
            time_limit: seg.time_limit,
            seed,
            pushes: Vec::new(),
        };
        let mut logger = RolloutLogger::new(panda, stage.robot_field(job.spec.attached));
        let rollout = run_on(
            robot,
            &stage,
            &camera,
            &view,
            seg.skill,
            &task,
            &job.spec,
            &mut map,
            &mut |v| logger.observe(v),
        )
        .with_context(|| format!("{} of {id}", seg.name))?;
        let task_name = segment_task(chain.name, k + 1, &seg.name);
        let seg_id = format!("{id}-{}-{}", k + 1, seg.name);
        let result = score(
            panda,
            &Scoring {
                task: &task_name,
                skill: &seg.name,
                id: &seg_id,
                job,
                placement,
                demo_path: &seg.demo_path,
                base_path: None,
                base_trajectory: None,
                fresh_map: !chain_job.keep_map,
            },
            &rollout,
        )?;
        if logs.wants(&result) {
            let log = finish_log(
                logger,
                robot,
                &stage,
                &rollout,
                &result,
                &seg.demo_path,
                None,
            )?;
            out_logs.push((seg_id, log));
        }
        if let Some(f) = &rollout.followed {
            let mut state = stage.state.clone();
            state.insert(seg.follow.as_ref().expect("followed").body.clone(), f.angle);
            seen.push((stage.scene.clone(), stage.scene.posed(&state)?));
        }
        q = rollout.samples.last().map_or(q, |s| Q::from(s.q));
        let go_on = rollout.reached && rollout.stopped.is_none();
        segments.push(result);
        rollouts.push(rollout);
        if !go_on {
            break;
        }
    }
    let all_ran = rollouts.len() == chain.segments.len();
    let joined = join(&rollouts, all_ran);
    let demo_path: Vec<Point3<f64>> = chain
        .segments
        .iter()
        .flat_map(|s| s.demo_path.iter().copied())
        .collect();
    let chain_result = score(
        panda,
        &Scoring {
            task: chain.name,
            skill: &chain.skills(),
            id: &id,
            job,
            placement,
            demo_path: &demo_path,
            base_path: None,
            base_trajectory: None,
            fresh_map: !chain_job.keep_map,
        },
        &joined,
    )?;
    Ok(ChainRun {
        result: ChainResult {
            chain_job: *chain_job,
            chain: chain_result,
            segments,
        },
        rollouts,
        logs: out_logs,
    })
}

/// Forgets the map's points within a voxel of the bodies `names` as some earlier kitchen
/// `seen` had them, unless they are that near the bodies in `now` too: how many.
pub fn forget_moved(
    map: &mut CloudMap,
    names: &[String],
    seen: &[(Scene, PosedScene)],
    now: (&Scene, &PosedScene),
) -> usize {
    let bodies = |scene: &Scene| -> Vec<usize> {
        names
            .iter()
            .filter_map(|n| scene.bodies().iter().position(|b| &b.name == n))
            .collect()
    };
    let near = |posed: &PosedScene, bodies: &[usize], p: &Point3<f64>| {
        bodies
            .iter()
            .any(|&b| posed.body_distance(b, &p.coords).0 < VOXEL)
    };
    let before: Vec<(&PosedScene, Vec<usize>)> = seen.iter().map(|(s, p)| (p, bodies(s))).collect();
    let current = bodies(now.0);
    map.forget(|p| before.iter().any(|(posed, b)| near(posed, b, p)) && !near(now.1, &current, p))
}

/// Runs (or reloads, where its result file exists and is this job's) this shard's chain jobs
/// in parallel, writing `runs/<id>.json` and the logs and keeping the joined TCP paths `keep`
/// wants of the chains it runs ([`join`]); `done` after each.
pub fn run_chains(
    chain: &Chain<'_>,
    jobs: &[ChainJob],
    shard: Shard,
    dir: &Path,
    logs: Logs,
    keep: &KeptPaths,
    done: &(dyn Fn(&ChainResult) + Sync),
) -> Result<Vec<ChainResult>> {
    let skills = chain.skills();
    resumable(
        jobs,
        shard,
        dir,
        &|job| job.id(chain.name),
        // A result of the same job under another list of skills (an earlier version of the
        // chain) is not reused.
        &|job, r: &ChainResult| {
            r.chain_job == *job && r.chain.task == chain.name && r.chain.skill == skills
        },
        &|job, id| {
            let run = run_chain(chain, job, logs).with_context(|| format!("chain {id}"))?;
            if keep.wants(id) {
                let ran = run.result.segments.len() == chain.segments.len();
                keep.offer(id, chain.robot.panda, &join(&run.rollouts, ran))?;
            }
            Ok((run.result, run.logs))
        },
        done,
    )
}
