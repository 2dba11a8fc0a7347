//! OPEN DISHWASHER WITH STACKED CUPS as a chain (decision 0023): GRASP DOORHANDLE, OPEN DOOR
//! with the door following the hand, the hand-off (the door pushed on to 75°, the lower rack
//! pulled out, a plate given to the hand, PLACE PLATE IN RACK's stack of cups put on its
//! path), a reach to PLACE PLATE IN RACK's start, and PLACE PLATE IN RACK.
//!
//! The stacks arrive at the hand-off because 36 of PLACE PLATE IN RACK's 40 stand within 5 cm
//! of the arm at OPEN DOOR's start or goal (12 meet it): its path crosses where the arm stands
//! to open the door.

use std::path::Path;

use anyhow::{Context, Result};
use experiments::bench::Shard;
use experiments::robot_study::{Chain, Follow, Placement, RolloutResult, Segment, Stage};
use fields::{ContractiveSystem, LinearSystem, Matrix};
use kinematics_panda::ARM_JOINTS;

use super::chain::{REACH_RATE, REACH_TIME, fitting, line_path, run_rows};
use super::{BenchDishwasherArgs, Shared};

/// The chain's name (the task of its results).
pub const OPENING: &str = "open-dishwasher-with-stacked-cups";
/// The door's name in the kitchen.
const DOOR: &str = "door";

/// Runs the chain over this shard's jobs (the rows of [`chain_jobs`](super::chain::chain_jobs))
/// with PLACE PLATE IN RACK's stacks `placements` (those that stand in the reach's and PLACE
/// PLATE IN RACK's kitchens, clear of their ends): the chains' and their skills' results, and
/// how many stacks were left out.
pub(super) fn run_opening(
    shared: &Shared,
    args: &BenchDishwasherArgs,
    shard: Shard,
    root: &Path,
    cache: &Path,
    placements: &[Placement],
) -> Result<(Vec<RolloutResult>, usize)> {
    let panda = &shared.panda;
    let load = |name| shared.load(name, args, root, cache);
    let grasp = load("grasp-doorhandle")?;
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
    // The door pushed open, the lower rack pulled out with its plates.
    let moved = [DOOR, "lower-rack", "plates"].map(String::from).to_vec();
    let segments = vec![
        Segment {
            name: "grasp-doorhandle".into(),
            script: grasp.demos.script.clone(),
            skill: &grasp.skill,
            goal: grasp.skill.attractor(),
            time_limit: grasp.task.time_limit,
            demo_path: grasp.demo_path.clone(),
            follow: None,
            forget: Vec::new(),
            stacked: false,
        },
        Segment {
            name: "open-door".into(),
            script: open.demos.script.clone(),
            skill: &open.skill,
            goal: open.skill.attractor(),
            time_limit: open.task.time_limit,
            demo_path: open.demo_path.clone(),
            follow: Some(follow.clone()),
            forget: Vec::new(),
            stacked: false,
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
            stacked: true,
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
            stacked: true,
        },
    ];
    // The stacks are put in place at the hand-off: those kept stand in the kitchens of the
    // skills they stand in, clear of each one's start and goal.
    let mut checks: Vec<(Stage, [fields::Vector<ARM_JOINTS>; 2])> = Vec::new();
    let mut from = grasp.task.start;
    for seg in &segments {
        if seg.stacked {
            let stage = Stage::new(&robot, &shared.kitchen, &seg.script, &[])?;
            checks.push((stage, [from, seg.goal]));
        }
        from = seg.goal;
    }
    let kept = fitting(&robot, placements, &checks)?;
    let chain = Chain {
        name: OPENING,
        robot: &robot,
        kitchen: &shared.kitchen,
        segments,
        start: grasp.task.start,
        seed: args.seed,
        placements,
    };
    let demos = [grasp.demo_path.as_slice(), &open.demo_path, &rack.demo_path];
    let out = run_rows(
        &chain,
        &kept,
        args,
        shard,
        "OPEN DISHWASHER WITH STACKED CUPS",
        &demos,
    )?;
    Ok((out, placements.len() - kept.len()))
}
