//! EMPTYING A DISHWASHER as a chain (decision 0023): PLACE PLATE, the hand-off (the plate
//! taken from the hand, the lower rack pushed in and the upper pulled out, which the kept map
//! forgets where they were), a reach to a way point on PLACE CUP's way out of the upper rack,
//! the approach from there to the cup, and PLACE CUP, with PLACE PLATE's stack of cups
//! standing throughout.

use std::path::Path;

use anyhow::{Context, Result};
use experiments::bench::Shard;
use experiments::robot_study::{
    self as study, Chain, ChainJob, ChainResult, Job, KeptPaths, Method, Placement, RolloutResult,
    RolloutSpec, Segment, Solver, Stage,
};
use fields::{ContractiveSystem, LinearSystem, Matrix};
use kinematics_panda::ARM_JOINTS;
use nalgebra::Point3;
use scene::PartRef;

use super::{BASE_SPEC, BenchDishwasherArgs, Shared, spec_of};
use crate::progress::Progress;

/// The chain's name (the task of its results).
pub const CHAIN: &str = "emptying-a-dishwasher";
/// The reach's and the approach's rate (1/s): `q̇ = −0.5 (q − q_goal)`, under 1 rad/s on every
/// joint from PLACE PLATE's goal, and within 1 cm of the goal in about 10 s.
pub const REACH_RATE: f64 = 0.5;
/// The reach's time limit (s).
pub const REACH_TIME: f64 = 20.0;
/// Samples of the reach's straight joint-space line, its "demonstration".
const LINE_SAMPLES: usize = 100;

/// The chain's rollouts of one placement. The main rows: the skill alone, and SDC and SDDC
/// with the support, the map kept. With the ablations: SDC and SDDC with the support on a
/// fresh map at each skill, and SDDC without the support on the map kept and on a fresh one.
/// The other ablations are [`chain_ablation_jobs`].
pub fn chain_jobs(placement: Option<usize>, ablations: bool) -> Vec<ChainJob> {
    let sddc = spec_of(Method::Sddc);
    // SDDC with the barrier uncut, the ablation of the support.
    let bare = RolloutSpec {
        support: false,
        ..sddc
    };
    let mut rows = vec![
        (BASE_SPEC, true),
        (spec_of(Method::Sdc), true),
        (sddc, true),
    ];
    if ablations {
        rows.extend([
            (spec_of(Method::Sdc), false),
            (sddc, false),
            (bare, true),
            (bare, false),
        ]);
    }
    rows.into_iter()
        .map(|(spec, keep_map)| ChainJob {
            job: Job { spec, placement },
            keep_map,
        })
        .collect()
}

/// The chain's further ablations at one placement, all on the map kept: SDDC with the support
/// nearest point first, on the exact cloud and without the held object's field, SDC and SDDC
/// with the tapered fallback (and SDDC's nearest point first with it), the baselines MM,
/// ARPF and DT, and with `solvers` SDC and SDDC with the support by the Euler and RK4 flows.
pub fn chain_ablation_jobs(placement: Option<usize>, solvers: bool) -> Vec<ChainJob> {
    let sddc = spec_of(Method::Sddc);
    let mut rows = Vec::new();
    if solvers {
        for solver in [Solver::Euler, Solver::Rk4] {
            for method in [Method::Sdc, Method::Sddc] {
                rows.push(RolloutSpec {
                    solver,
                    ..spec_of(method)
                });
            }
        }
    }
    rows.extend([
        RolloutSpec {
            nearest_first: true,
            ..sddc
        },
        RolloutSpec {
            exact_cloud: true,
            ..sddc
        },
        RolloutSpec {
            attached: false,
            ..sddc
        },
        RolloutSpec {
            tapered_fallback: true,
            ..spec_of(Method::Sdc)
        },
        RolloutSpec {
            tapered_fallback: true,
            ..sddc
        },
        RolloutSpec {
            tapered_fallback: true,
            nearest_first: true,
            ..sddc
        },
    ]);
    rows.extend([Method::Mm, Method::Arpf, Method::Dt].map(spec_of));
    rows.into_iter()
        .map(|spec| ChainJob {
            job: Job { spec, placement },
            keep_map: true,
        })
        .collect()
}

/// A part of the kitchen by body and part.
fn part(body: &str, part: &str) -> PartRef {
    PartRef {
        body: body.into(),
        part: part.into(),
    }
}

/// The TCP path of the straight joint-space line from `a` to `b`.
pub(super) fn line_path(
    panda: &kinematics_panda::Panda,
    a: &fields::Vector<ARM_JOINTS>,
    b: &fields::Vector<ARM_JOINTS>,
) -> Result<Vec<Point3<f64>>> {
    let tcp = panda.link("panda_hand_tcp")?;
    Ok((0..LINE_SAMPLES)
        .map(|k| {
            let s = k as f64 / (LINE_SAMPLES - 1) as f64;
            let q = a + (b - a) * s;
            Point3::from(panda.forward_kinematics(&q).get(tcp).translation.vector)
        })
        .collect())
}

/// Runs the chain over this shard's jobs, with PLACE PLATE's stacks `placements` (those
/// that also stand in PLACE CUP's kitchen, clear of the reach's and PLACE CUP's ends): the
/// chains' and their skills' results, and how many stacks were left out.
pub(super) fn run_emptying(
    shared: &Shared,
    args: &BenchDishwasherArgs,
    shard: Shard,
    root: &Path,
    cache: &Path,
    placements: &[Placement],
) -> Result<(Vec<RolloutResult>, usize)> {
    let panda = &shared.panda;
    let load = |name| shared.load(name, args, root, cache);
    let plate = load("place-plate")?;
    let cup = load("place-cup")?;
    // After the hand-off: the plate is gone from the rack and the hand, the racks moved.
    let mut cup_script = cup.demos.script.clone();
    cup_script.removed.push(part("plates", "plate-0"));
    // The reach: nothing held, the cup still in its rack, which the fingers close around.
    let reach_script = study::reach_script(&cup_script, &part("cups", "cup-0"));
    let cup_start = cup.task.start;
    let robot = shared.robot();
    // The reach goes out of PLACE PLATE's goal to a way point on PLACE CUP's own way out of
    // the rack, then straight into the cup's grasp: the one straight line passes 0.7 mm from
    // the dishwasher's top panel (decision 0023, "The reach's way point").
    let plate_goal = plate.skill.attractor();
    let reach_stage = Stage::new(&robot, &shared.kitchen, &reach_script, &[])?;
    let (_, via) = study::reach_via(panda, &reach_stage, &plate_goal, &cup.demos.demos[0].q)
        .context("the reach's way point")?;
    let rate = -REACH_RATE * Matrix::<ARM_JOINTS>::identity();
    let reach = LinearSystem::new(rate, via)?;
    let approach = LinearSystem::new(rate, cup_start)?;
    let segments = vec![
        Segment {
            name: "place-plate".into(),
            script: plate.demos.script.clone(),
            skill: &plate.skill,
            goal: plate.skill.attractor(),
            time_limit: plate.task.time_limit,
            demo_path: plate.demo_path.clone(),
            follow: None,
            forget: Vec::new(),
            stacked: true,
        },
        Segment {
            name: "reach".into(),
            script: reach_script.clone(),
            skill: &reach,
            goal: via,
            time_limit: REACH_TIME,
            demo_path: line_path(panda, &plate_goal, &via)?,
            follow: None,
            // The lower rack pushed in with its plates, the upper pulled out.
            forget: ["lower-rack", "plates", "upper-rack"]
                .map(String::from)
                .to_vec(),
            stacked: true,
        },
        Segment {
            name: "approach".into(),
            script: reach_script,
            skill: &approach,
            goal: cup_start,
            time_limit: REACH_TIME,
            demo_path: line_path(panda, &via, &cup_start)?,
            follow: None,
            forget: Vec::new(),
            stacked: true,
        },
        Segment {
            name: "place-cup".into(),
            script: cup_script,
            skill: &cup.skill,
            goal: cup.skill.attractor(),
            time_limit: cup.task.time_limit,
            demo_path: cup.demo_path.clone(),
            follow: None,
            forget: Vec::new(),
            stacked: true,
        },
    ];
    // The stacks that stand in every later skill's kitchen, clear of its ends (it starts at
    // the goal of the one before).
    let later: Vec<(Stage, [fields::Vector<ARM_JOINTS>; 2])> = segments
        .windows(2)
        .map(|w| {
            let stage = Stage::new(&robot, &shared.kitchen, &w[1].script, &[])?;
            Ok((stage, [w[0].goal, w[1].goal]))
        })
        .collect::<Result<_>>()?;
    let kept = fitting(&robot, placements, &later)?;
    let chain = Chain {
        name: CHAIN,
        robot: &robot,
        kitchen: &shared.kitchen,
        segments,
        start: plate.task.start,
        seed: args.seed,
        placements,
    };
    let demos = [plate.demo_path.as_slice(), &cup.demo_path];
    let out = run_rows(&chain, &kept, args, shard, "EMPTYING A DISHWASHER", &demos)?;
    Ok((out, placements.len() - kept.len()))
}

/// The indices of the stacks `placements` that stand in each of the kitchens `checks` (a
/// stage and the configurations it must be clear of at the study's `clear_ends`).
pub(super) fn fitting(
    robot: &study::Robot<'_>,
    placements: &[Placement],
    checks: &[(Stage, [fields::Vector<ARM_JOINTS>; 2])],
) -> Result<Vec<usize>> {
    let clear = study::PlacementConfig::default().clear_ends;
    let mut kept = Vec::new();
    for p in placements {
        let mut ok = true;
        for (stage, ends) in checks {
            ok = ok && study::fits(robot, stage, p, ends, clear)?;
        }
        if ok {
            kept.push(p.index);
        }
    }
    Ok(kept)
}

/// Runs `chain`'s rows ([`chain_jobs`]) in the kitchen alone and at the stacks `kept` (this
/// shard's, resumable), draws the figure `title` at the first stack with the skills' first
/// demonstrations `demos` (from the paths of the chains just run), and gives every chain's
/// result followed by its skills'.
pub(super) fn run_rows(
    chain: &Chain<'_>,
    kept: &[usize],
    args: &BenchDishwasherArgs,
    shard: Shard,
    title: &str,
    demos: &[&[Point3<f64>]],
) -> Result<Vec<RolloutResult>> {
    let name = chain.name;
    let ablations = !args.quick;
    let mut jobs = chain_jobs(None, ablations);
    for &p in kept {
        jobs.extend(chain_jobs(Some(p), ablations));
    }
    if ablations {
        jobs.extend(chain_ablation_jobs(None, true));
        for &p in kept {
            jobs.extend(chain_ablation_jobs(Some(p), true));
        }
    }
    let figure = kept.first().map(|&p| figure_jobs(p, ablations));
    let paths = KeptPaths::new(figure.iter().flatten().map(|j| j.id(name)));
    let bar = Progress::new(jobs.len() as u64, format!("{name}: chains"), "chains");
    let logs = super::study_logs(args.logs);
    let results = study::run_chains(chain, &jobs, shard, &args.out, logs, &paths, &|r| {
        bar.inc(1);
        bar.set_message(r.chain.id.clone());
    })
    .with_context(|| format!("running {name}"))?;
    bar.finish_and_clear();
    if shard == Shard::ALL
        && let (Some(&p), Some(figure)) = (kept.first(), figure)
    {
        let bar = Progress::new(1, format!("{name} (placement {p})"), "figures");
        let svg = chain_figure(chain, p, &figure, (&results, &paths), title, demos)?;
        experiments::files::write_atomic(
            &args.out.join("figures").join(format!("{name}.svg")),
            svg.as_bytes(),
        )?;
        bar.finish_and_clear();
    }
    let mut out = Vec::new();
    for r in results {
        out.push(r.chain);
        out.extend(r.segments);
    }
    Ok(out)
}

/// The chains of the figure at placement `p`: the main rows, and with the ablations SDDC on a
/// fresh map.
pub(super) fn figure_jobs(p: usize, ablations: bool) -> Vec<ChainJob> {
    let mut jobs = chain_jobs(Some(p), false);
    if ablations {
        jobs.push(ChainJob {
            keep_map: false,
            ..jobs[2]
        });
    }
    jobs
}

/// The chain `title` at placement `p`: per chain job of `jobs`, the TCP path of the whole
/// chain beside its skills' first demonstrations `demos`, over the last skill's kitchen with
/// the stack, from above and from the side. Each job's result is taken from the run's
/// `results` and its path from `paths` where the run executed it; any other is rerun.
pub(super) fn chain_figure(
    chain: &Chain<'_>,
    p: usize,
    jobs: &[ChainJob],
    (results, paths): (&[ChainResult], &KeptPaths),
    title: &str,
    demos: &[&[Point3<f64>]],
) -> Result<String> {
    let last = chain.segments.last().context("a chain without skills")?;
    let placement = chain.placements.get(p).context("no such placement")?;
    let stage = Stage::new(
        chain.robot,
        chain.kitchen,
        &last.script,
        &[placement.body()],
    )?;
    let mut names = Vec::new();
    let mut tcp_paths = Vec::new();
    for job in jobs {
        let id = job.id(chain.name);
        let found = results.iter().find(|r| r.chain_job == *job);
        let (result, path) = match (paths.take(&id), found) {
            (Some(path), Some(result)) => (result.clone(), path),
            _ => {
                let run = study::run_chain(chain, job, study::Logs::None)?;
                let ran = run.result.segments.len() == chain.segments.len();
                let path = study::join(&run.rollouts, ran).tcp_path(chain.robot.panda)?;
                (run.result, path)
            }
        };
        let r = &result.chain;
        let skills = result.segments.len();
        names.push(format!(
            "{}{}{}: {} (D_min true {:.0} mm{})",
            match r.method {
                Method::Skill => "the skill alone".to_string(),
                m => m.name().to_uppercase(),
            },
            if job.job.spec.support {
                ", support"
            } else {
                ""
            },
            if job.keep_map { "" } else { ", fresh map" },
            if r.success { "success" } else { "failure" },
            1e3 * r.d_min_true,
            if skills < chain.segments.len() {
                format!(", stopped in skill {skills}")
            } else {
                String::new()
            },
        ));
        tcp_paths.push(path);
    }
    let panels = super::figures::path_panels(&names, tcp_paths, &stage.posed, demos);
    reports::scene_view::demos_svg(
        &format!(
            "{title} around {} stacked cups (placement {p}): its skills' first demonstrations and the executed chain",
            placement.levels
        ),
        &panels,
    )
}
