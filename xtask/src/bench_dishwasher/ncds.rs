//! The paper's NCDS executed beside the flow skill (decision 0023): PLACE PLATE learned as a
//! 7-D NCDS with its default settings (trained once, cached), run in the same loop among the
//! same stacks: the NCDS alone, and SDC and SDDC with the plate's field over the robot field.

use std::path::Path;

use anyhow::{Context, Result};
use experiments::bench::Shard;
use experiments::robot_study::{
    self as study, Job, Method, Placement, RolloutResult, Stage, TaskSetup,
};
use fields::ContractiveSystem;

use super::{BenchDishwasherArgs, Shared, spec_of};
use crate::progress::Progress;

/// The task of the NCDS's rollouts (PLACE PLATE's with the NCDS as its skill).
pub const NCDS_TASK: &str = "place-plate-ncds";

/// The NCDS's rollouts of one placement (`None`: the kitchen alone): the NCDS alone, and SDC
/// and SDDC with the plate's field (Convex flow, every point, the camera's cloud).
pub fn ncds_jobs(placement: Option<usize>) -> Vec<Job> {
    [Method::Skill, Method::Sdc, Method::Sddc]
        .into_iter()
        .map(|method| Job {
            spec: spec_of(method),
            placement,
        })
        .collect()
}

/// Runs PLACE PLATE's NCDS over this shard's jobs at PLACE PLATE's stacks `placements` (full
/// runs only; `--quick` leaves it out): the results.
pub(super) fn run_ncds(
    shared: &Shared,
    args: &BenchDishwasherArgs,
    shard: Shard,
    root: &Path,
    cache: &Path,
    placements: &[Placement],
) -> Result<Vec<RolloutResult>> {
    let panda = &shared.panda;
    let skills = experiments::dishwasher::demonstrate_named(
        &root.join(experiments::dishwasher::SKILLS_DIR),
        "place-plate",
        panda,
        &shared.hulls,
        &shared.kitchen,
    )?;
    let demos = skills
        .into_iter()
        .next()
        .context("no demonstrations of place-plate")?;
    let data = scenario::skill::SkillData {
        name: demos.file.clone(),
        ..experiments::dishwasher::skill_data(&demos)?
    };
    let (weights, _, _) =
        crate::train_skill::trained_ncds(&data, ncds::TrainConfig::default().epochs, cache)?;
    let skill = ncds::Ncds::<7>::new(&weights).context("the NCDS of place-plate")?;
    let (demo_path, task) = super::demo_task(panda, &demos, skill.attractor(), args.seed)?;
    let robot = shared.robot();
    // The NCDS alone without cups: the path its avoidance is compared with.
    let free = Stage::new(&robot, &shared.kitchen, &demos.script, &[])?;
    let (_, base_path, base_trajectory) = super::alone(&robot, &free, &skill, &task)?;
    let mut jobs = ncds_jobs(None);
    for p in placements {
        jobs.extend(ncds_jobs(Some(p.index)));
    }
    let setup = TaskSetup {
        task: NCDS_TASK,
        skill_name: &demos.file,
        robot: &robot,
        kitchen: &shared.kitchen,
        script: &demos.script,
        skill: &skill,
        task_spec: task,
        placements,
        demo_path: &demo_path,
        base_path: Some(&base_path),
        base_trajectory: Some(&base_trajectory),
    };
    let bar = Progress::new(
        jobs.len() as u64,
        format!("{NCDS_TASK}: rollouts"),
        "rollouts",
    );
    let results = study::run_jobs(
        &setup,
        &jobs,
        shard,
        &args.out,
        super::study_logs(args.logs),
        &study::KeptPaths::default(),
        &|r: &RolloutResult| {
            bar.inc(1);
            bar.set_message(r.id.clone());
        },
    )
    .with_context(|| format!("running {NCDS_TASK}"))?;
    bar.finish_and_clear();
    Ok(results)
}
