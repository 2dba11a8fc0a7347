//! OPEN DISHWASHER WITH STACKED CUPS as a chain (decision 0023): OPEN DOOR with the door
//! following the hand, the hand-off (the door pushed on to 75°, the lower rack pulled out, a
//! plate given to the hand), a reach to PLACE PLATE IN RACK's start, and PLACE PLATE IN RACK,
//! with PLACE PLATE IN RACK's stack of cups standing throughout.
//!
//! GRASP DOORHANDLE is not part of it yet: its demonstrations end on the handle in another
//! branch of the arm's inverse kinematics than OPEN DOOR's start (1.96 rad apart on joint 2),
//! and OPEN DOOR from there slips off the handle in every row (decision 0023). Its starting
//! pose, above the counter's edge, is also where PLACE PLATE IN RACK's stacks stand.

use std::path::Path;

use anyhow::{Context, Result};
use experiments::bench::Shard;
use experiments::robot_study::{
    self as study, Chain, Follow, Placement, RolloutResult, Segment, Stage,
};
use fields::{ContractiveSystem, LinearSystem, Matrix};
use kinematics_panda::ARM_JOINTS;

use super::chain::{REACH_RATE, REACH_TIME, chain_figure, chain_jobs, line_path};
use super::{BenchDishwasherArgs, Shared, load_skill};
use crate::progress::Progress;

/// The chain's name (the task of its results).
pub const OPENING: &str = "open-dishwasher-with-stacked-cups";
/// The door's name in the kitchen.
const DOOR: &str = "door";

/// Runs the chain over this shard's jobs (the rows of [`chain_jobs`]) with PLACE PLATE IN
/// RACK's stacks `placements` (those that stand in every skill's kitchen, the door anywhere
/// on its way, clear of every skill's ends): the chains' and their skills' results, and how
/// many stacks were left out.
pub(super) fn run_opening(
    shared: &Shared,
    args: &BenchDishwasherArgs,
    shard: Shard,
    root: &Path,
    cache: &Path,
    placements: &[Placement],
) -> Result<(Vec<RolloutResult>, usize)> {
    let panda = &shared.panda;
    let load = |name| {
        load_skill(
            name,
            panda,
            &shared.hulls,
            &shared.kitchen,
            root,
            cache,
            args.seed,
        )
    };
    let open = load("open-door")?;
    let rack = load("place-plate-in-rack")?;
    // OPEN DOOR lets go where its script leaves the door.
    let let_go = open
        .demos
        .script
        .waypoints
        .iter()
        .rev()
        .find_map(|w| w.state.get(DOOR).copied())
        .context("OPEN DOOR's script never sets the door")?;
    let follow = Follow {
        body: DOOR.into(),
        let_go,
    };
    // The reach: in PLACE PLATE IN RACK's kitchen (door open, lower rack out), nothing held
    // yet, touching nothing.
    let mut reach_script = rack.demos.script.clone();
    reach_script.name = "REACH".into();
    reach_script.held = None;
    reach_script.touches.clear();
    let rack_start = rack.task.start;
    let reach = LinearSystem::new(-REACH_RATE * Matrix::<ARM_JOINTS>::identity(), rack_start)?;
    let robot = shared.robot();
    let moved = vec![DOOR.to_string(), "lower-rack".to_string()];
    let segments = vec![
        Segment {
            name: "open-door".into(),
            script: open.demos.script.clone(),
            skill: &open.skill,
            goal: open.skill.attractor(),
            time_limit: open.task.time_limit,
            demo_path: open.demo_path.clone(),
            follow: Some(follow.clone()),
            forget: Vec::new(),
        },
        Segment {
            name: "reach".into(),
            script: reach_script,
            skill: &reach,
            goal: rack_start,
            time_limit: REACH_TIME,
            demo_path: line_path(panda, &open.skill.attractor(), &rack_start)?,
            follow: None,
            forget: moved,
        },
        Segment {
            name: "place-plate-in-rack".into(),
            script: rack.demos.script.clone(),
            skill: &rack.skill,
            goal: rack.skill.attractor(),
            time_limit: rack.task.time_limit,
            demo_path: rack.demo_path.clone(),
            follow: None,
            forget: Vec::new(),
        },
    ];
    // The stacks that stand in every skill's kitchen (OPEN DOOR's with the door closed,
    // half way and let go), clear of each skill's start and goal.
    let mut checks: Vec<(Stage, [fields::Vector<ARM_JOINTS>; 2])> = Vec::new();
    let mut from = open.task.start;
    for seg in &segments {
        let mut states = vec![seg.script.state.clone()];
        if seg.follow.is_some() {
            for angle in [let_go / 2.0, let_go] {
                let mut s = seg.script.state.clone();
                s.insert(DOOR.into(), angle);
                states.push(s);
            }
        }
        for state in states {
            let mut script = seg.script.clone();
            script.state = state;
            let stage = Stage::new(&robot, &shared.kitchen, &script, &[])?;
            checks.push((stage, [from, seg.goal]));
        }
        from = seg.goal;
    }
    let clear = study::PlacementConfig::default().clear_ends;
    let mut kept = Vec::new();
    for p in placements {
        let mut ok = true;
        for (stage, ends) in &checks {
            ok = ok && study::fits(&robot, stage, p, ends, clear)?;
        }
        if ok {
            kept.push(p.index);
        }
    }
    let chain = Chain {
        name: OPENING,
        robot: &robot,
        kitchen: &shared.kitchen,
        segments,
        start: open.task.start,
        seed: args.seed,
        placements,
    };
    let mut jobs = chain_jobs(None, !args.quick);
    for &p in &kept {
        jobs.extend(chain_jobs(Some(p), !args.quick));
    }
    let bar = Progress::new(jobs.len() as u64, format!("{OPENING}: chains"), "chains");
    let logs = super::study_logs(args.logs);
    let results = study::run_chains(&chain, &jobs, shard, &args.out, logs, &|r| {
        bar.inc(1);
        bar.set_message(r.chain.id.clone());
    })
    .with_context(|| format!("running {OPENING}"))?;
    bar.finish_and_clear();
    if shard == Shard::ALL
        && let Some(&p) = kept.first()
    {
        let bar = Progress::new(1, format!("{OPENING} (placement {p})"), "figures");
        let title = "OPEN DISHWASHER WITH STACKED CUPS";
        let demos = [open.demo_path.as_slice(), &rack.demo_path];
        let svg = chain_figure(&chain, p, title, &demos)?;
        experiments::files::write_atomic(
            &args.out.join("figures").join(format!("{OPENING}.svg")),
            svg.as_bytes(),
        )?;
        bar.finish_and_clear();
    }
    let mut out = Vec::new();
    for r in results {
        out.push(r.chain);
        out.extend(r.segments);
    }
    Ok((out, placements.len() - kept.len()))
}
