//! `cargo xtask bench-dishwasher`: the robot study in the simulated kitchen (issue 24).
//! Fig. 11's experiment (PLACE PLATE over the robot field) and Fig. 17's (PLACE PLATE IN RACK
//! over the configuration-space distance field): a stack of cups at seeded placements on the
//! skill's path, the skill alone against SDC and SDDC with the held plate's field attached and
//! not, on the live camera cloud, followed by the impedance tracker; then the perturbations of
//! Fig. 12 and 15 and the loop budget.

mod chain;
mod committed;
mod figures;
mod ncds;
mod opening;
mod perturb;

pub use committed::{COMMITTED_TABLES, commit_results, committed_page};

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use experiments::bench::Shard;
use experiments::robot_study::{
    self as study, Job, Method, PlacementConfig, Robot, RobotField, RolloutResult, RolloutSpec,
    Solver, Stage, Task, TaskSetup, TrackerKind,
};
use fields::ContractiveSystem;
use kinematics_panda::{Panda, RdfConfig, RobotHulls, RobotMeshes};
use nalgebra::Point3;

use crate::progress::Progress;

/// Options of `bench-dishwasher`.
#[derive(Debug, clap::Args)]
pub struct BenchDishwasherArgs {
    /// Output directory: DIR/{results.json, tables.md, runs/*.json, logs/*.mcap}.
    #[arg(long)]
    pub out: PathBuf,
    /// 4 placements instead of 40, the main rows only (no ablations), smaller CDF networks.
    #[arg(long)]
    pub quick: bool,
    /// Run only this share of the rollouts (`I/N`); the results merge by rerunning without it.
    #[arg(long)]
    pub shard: Option<String>,
    /// Seed of the placements and the camera noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Which rollouts get a Foxglove log (DIR/logs/<id>.mcap, about 3 MB each): all, some
    /// (those without cups, those of placement 0, and the failures of SDC/SDDC with the held
    /// object's field) or none.
    #[arg(long, value_enum, default_value_t = LogChoice::Some)]
    pub logs: LogChoice,
}

/// `--logs`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogChoice {
    /// Every rollout.
    All,
    /// Those without cups, of placement 0, and SDC/SDDC's failures with the object's field.
    Some,
    /// None.
    None,
}

/// A task of the study: its skill, the robot field its avoidance is measured with, and its
/// figure.
#[derive(Debug, Clone, Copy)]
pub struct StudyTask {
    /// The task's (and its skill's) name.
    pub name: &'static str,
    /// The field of the study's main rollouts.
    pub field: RobotField,
    /// The figure's file stem and the paper's number.
    pub figure: &'static str,
}

/// The study's tasks: PLACE PLATE (EMPTYING A DISHWASHER's first skill) over the robot field
/// (Fig. 11) and PLACE PLATE IN RACK over the CDF's network (Fig. 17).
pub const TASKS: [StudyTask; 2] = [
    StudyTask {
        name: "place-plate",
        field: RobotField::Rdf,
        figure: "fig11",
    },
    StudyTask {
        name: "place-plate-in-rack",
        field: RobotField::CdfNet,
        figure: "fig17",
    },
];

/// The settings every rollout starts from: the skill alone (Convex flow, every point, the
/// held object's field on, the impedance tracker, the camera's cloud, the robot field).
pub const BASE_SPEC: RolloutSpec = RolloutSpec {
    method: Method::Skill,
    solver: Solver::Convex,
    nearest_first: false,
    attached: true,
    tracker: TrackerKind::Impedance,
    exact_cloud: false,
    field: RobotField::Rdf,
    support: false,
    tapered_fallback: false,
};

/// The study's spec of `method`: [`BASE_SPEC`] with it, and for SDC and SDDC the barrier's
/// compact support (`study::SUPPORT`), so that no surface beside a goal bends the skill there
/// (decision 0023). The skill alone and the baselines have no barrier to cut. Every row of
/// the study, the chains, the NCDS, the perturbations, the figures and the timed loop starts
/// from it.
pub fn spec_of(method: Method) -> RolloutSpec {
    RolloutSpec {
        method,
        support: matches!(method, Method::Sdc | Method::Sddc),
        ..BASE_SPEC
    }
}

/// The rollouts of one placement (`None`: the kitchen alone), the ablations with them or not
/// (`--quick` runs the main rows only).
/// - Over the robot field: the skill alone, and SDC and SDDC (with the barrier's support)
///   with the plate's field attached and not; with it, the ablations: Euler and RK4 flows,
///   nearest point first, the ideal tracker, the exact surface-sampled cloud, the barrier
///   without its support, the tapered fallback (every point and nearest point first), and
///   the baselines MM, ARPF and DT.
/// - Over the CDF: the skill alone, and SDC and SDDC over its network with nearest point
///   first (every point costs about a second a cycle, decision 0023), for the robot holding
///   the plate and not, on the exact cloud and without the support; over its stored sets
///   holding the plate; beside them, the robot field's SDC and SDDC with the plate's field,
///   every point, nearest point first and the exact cloud, and every point with the tapered
///   fallback; the baselines over the network (nearest point first) and over the robot field
///   (every point).
pub fn jobs_of(task: &StudyTask, placement: Option<usize>, ablations: bool) -> Vec<Job> {
    let mut specs = vec![BASE_SPEC];
    for method in [Method::Sdc, Method::Sddc] {
        let m = spec_of(method);
        let nearest = RolloutSpec {
            nearest_first: true,
            ..m
        };
        // The first two of each method are the main rows: the object's field on and off.
        let rows: Vec<RolloutSpec> = match task.field {
            RobotField::Rdf => vec![
                m,
                RolloutSpec {
                    attached: false,
                    ..m
                },
                RolloutSpec {
                    solver: Solver::Euler,
                    ..m
                },
                RolloutSpec {
                    solver: Solver::Rk4,
                    ..m
                },
                nearest,
                RolloutSpec {
                    tracker: TrackerKind::Ideal,
                    ..m
                },
                RolloutSpec {
                    exact_cloud: true,
                    ..m
                },
                RolloutSpec {
                    support: false,
                    ..m
                },
                RolloutSpec {
                    tapered_fallback: true,
                    ..m
                },
                RolloutSpec {
                    tapered_fallback: true,
                    ..nearest
                },
            ],
            RobotField::Cdf | RobotField::CdfNet | RobotField::CdfNetLever => {
                let net = RolloutSpec {
                    field: RobotField::CdfNet,
                    ..nearest
                };
                vec![
                    net,
                    RolloutSpec {
                        attached: false,
                        ..net
                    },
                    RolloutSpec {
                        exact_cloud: true,
                        ..net
                    },
                    RolloutSpec {
                        field: RobotField::Cdf,
                        ..nearest
                    },
                    m,
                    nearest,
                    RolloutSpec {
                        exact_cloud: true,
                        ..m
                    },
                    RolloutSpec {
                        field: RobotField::CdfNetLever,
                        ..nearest
                    },
                    RolloutSpec {
                        field: RobotField::CdfNetLever,
                        exact_cloud: true,
                        ..nearest
                    },
                    RolloutSpec {
                        support: false,
                        ..net
                    },
                    RolloutSpec {
                        tapered_fallback: true,
                        ..m
                    },
                ]
            }
        };
        specs.extend(
            rows.into_iter()
                .take(if ablations { usize::MAX } else { 2 }),
        );
    }
    // The baselines in joint space with the object's field: over the robot field, every
    // point; on the CDF's task also over its network, nearest point first.
    if ablations {
        for method in [Method::Mm, Method::Arpf, Method::Dt] {
            let m = spec_of(method);
            specs.push(m);
            if task.field != RobotField::Rdf {
                specs.push(RolloutSpec {
                    field: RobotField::CdfNet,
                    nearest_first: true,
                    ..m
                });
            }
        }
    }
    specs
        .into_iter()
        .map(|spec| Job { spec, placement })
        .collect()
}

/// The flow skills of the study's tasks, chains and perturbations.
const SKILLS: [&str; 6] = [
    "place-plate",
    "place-plate-in-rack",
    "place-cup",
    "grasp-doorhandle",
    "open-door",
    "move-sine",
];

/// A skill ready to run: its demonstrations, its flow skill (trained once, cached) and its
/// task from the first demonstration's start.
struct Loaded {
    demos: experiments::dishwasher::SkillDemos,
    skill: skill_flow::FlowSkill<7>,
    task: Task,
    demo_path: Vec<Point3<f64>>,
}

fn load_skill(
    name: &str,
    panda: &Panda,
    hulls: &RobotHulls,
    kitchen: &scene::Scene,
    root: &Path,
    cache: &Path,
    seed: u64,
) -> Result<Loaded> {
    let skills = experiments::dishwasher::demonstrate_named(
        &root.join(experiments::dishwasher::SKILLS_DIR),
        name,
        panda,
        hulls,
        kitchen,
    )?;
    let demos = skills
        .into_iter()
        .next()
        .with_context(|| format!("no demonstrations of {name}"))?;
    let data = experiments::dishwasher::skill_data(&demos)?;
    let data = scenario::skill::SkillData {
        name: demos.file.clone(),
        ..data
    };
    let (skill, _, _, _) =
        crate::train_skill::trained_flow::<7>(&data, &skill_flow::TrainConfig::default(), cache)?;
    let (demo_path, task) = demo_task(panda, &demos, skill.attractor(), seed)?;
    Ok(Loaded {
        demos,
        skill,
        task,
        demo_path,
    })
}

/// The first demonstration's TCP path, and the task from its start to `goal` with twice its
/// duration and 5 s to spare.
fn demo_task(
    panda: &Panda,
    demos: &experiments::dishwasher::SkillDemos,
    goal: fields::Vector<7>,
    seed: u64,
) -> Result<(Vec<Point3<f64>>, Task)> {
    let first = demos.demos.first().context("no demonstration")?;
    let tcp = panda.link("panda_hand_tcp")?;
    let demo_path = first
        .q
        .iter()
        .map(|q| Point3::from(panda.forward_kinematics(q).get(tcp).translation.vector))
        .collect();
    let task = Task {
        start: first.q[0],
        goal,
        time_limit: 2.0 * first.times.last().copied().unwrap_or(10.0) + 5.0,
        seed,
        pushes: Vec::new(),
    };
    Ok((demo_path, task))
}

/// The distillation of the CDF's networks: `fit-cdf`'s default (7 minutes each on 2 cores),
/// or for `--quick` a quarter of the samples for a quarter of the epochs (decision 0023).
fn distill_config(quick: bool) -> cdf::DistillConfig {
    let full = cdf::DistillConfig::default();
    if !quick {
        return full;
    }
    cdf::DistillConfig {
        samples: full.samples / 4,
        train: sdf_mlp::TrainConfig {
            epochs: full.train.epochs / 4,
            ..full.train.clone()
        },
        ..full
    }
}

/// What one task's rollouts gave.
struct TaskRun {
    results: Vec<RolloutResult>,
    /// The stacks of cups on its path.
    placements: Vec<study::Placement>,
    /// The loop's timings of placement 0 (full runs only).
    timings: Vec<reports::robot_study::LoopTiming>,
}

/// The robot, its field, its CDF and the kitchen: what every task shares.
struct Shared {
    panda: Panda,
    meshes: RobotMeshes,
    hulls: RobotHulls,
    rdf: kinematics_panda::RobotSdf,
    cdf: cdf::Cdf,
    /// The stored sets' cache key.
    cdf_key: String,
    cdf_net: cdf::CdfNet,
    kitchen: scene::Scene,
}

impl Shared {
    /// The skill `name` of this run ([`load_skill`] in the kitchen, seeded by `args`).
    fn load(
        &self,
        name: &str,
        args: &BenchDishwasherArgs,
        root: &Path,
        cache: &Path,
    ) -> Result<Loaded> {
        load_skill(
            name,
            &self.panda,
            &self.hulls,
            &self.kitchen,
            root,
            cache,
            args.seed,
        )
    }

    /// The robot with its learned field and no configuration-space distance field.
    fn robot(&self) -> Robot<'_> {
        Robot {
            panda: &self.panda,
            meshes: &self.meshes,
            hulls: &self.hulls,
            rdf: &self.rdf,
            cdf: None,
            cdf_net: None,
            cdf_lever: None,
        }
    }
}

/// Runs one task of the study: the skill alone without cups, the stacks on its path, the
/// task's jobs (this shard's), its figure and (all shards) its loop timing.
fn run_task(
    shared: &Shared,
    task_of: &StudyTask,
    args: &BenchDishwasherArgs,
    shard: Shard,
    root: &Path,
    cache: &Path,
) -> Result<TaskRun> {
    let panda = &shared.panda;
    let Loaded {
        demos,
        skill,
        task,
        demo_path,
    } = load_skill(
        task_of.name,
        panda,
        &shared.hulls,
        &shared.kitchen,
        root,
        cache,
        args.seed,
    )?;
    // The kitchen without cups, and the robot as it holds the skill's object.
    let bare_robot = shared.robot();
    let free = Stage::new(&bare_robot, &shared.kitchen, &demos.script, &[])?;
    // The CDF of the robot holding the object: the bare data with the object's sets added.
    let (held_cdf, held_net) = if task_of.field != RobotField::Rdf && demos.script.held.is_some() {
        let data = shared.cdf.data();
        let bar = Progress::new(
            data.grid.len() as u64,
            "the CDF's sets of the held object",
            "nodes",
        );
        let data = data.holding(panda, &free.hulls, |done, _| bar.set_position(done as u64))?;
        bar.finish_and_clear();
        let sets = cdf::Cdf::new(data)?.with_estimate(shared.cdf.estimate());
        // The held object's shape and grasp are part of the network's key.
        let key = format!("{} holding {:?}", shared.cdf_key, demos.script.held);
        let net = crate::cdf::distilled_net(
            &sets,
            &key,
            panda,
            &free.hulls,
            &distill_config(args.quick),
            cache,
            "the CDF network holding the object",
        )?;
        (Some(sets), Some(net))
    } else {
        (None, None)
    };
    // The network of the bare robot with the held object's lever term: the lever bounded
    // over the object's surface samples at every demonstration's configurations.
    let held_object = study::held_field(panda, &demos.script)?;
    let lever = match &held_object {
        Some(object) => {
            let samples = study::held_samples(&demos.script, study::HELD_SAMPLES, args.seed)?;
            let configurations: Vec<_> = demos.demos.iter().flat_map(|d| d.q.clone()).collect();
            cdf::lever_bound(panda, object.link, &samples, &configurations)
        }
        None => 0.0,
    };
    let held_lever = held_object.as_ref().map(|object| cdf::HeldByLever {
        bare: &shared.cdf_net as &dyn cdf::PointConfigField,
        panda,
        object,
        lever,
    });
    let robot = Robot {
        cdf: Some(study::RobotCdf {
            bare: &shared.cdf,
            held: held_cdf.as_ref().unwrap_or(&shared.cdf),
        }),
        cdf_net: Some(study::RobotCdf {
            bare: &shared.cdf_net,
            held: held_net.as_ref().unwrap_or(&shared.cdf_net),
        }),
        cdf_lever: held_lever.as_ref(),
        ..bare_robot
    };
    if held_lever.is_some() && task_of.field != RobotField::Rdf {
        eprintln!(
            "{}: the held object's lever arms are at most {lever:.3} m/rad",
            task_of.name
        );
    }
    // The skill alone in the kitchen without cups: the path the cups are put on.
    let bar = Progress::new(
        1,
        format!("{}: the skill alone, placing the cups", task_of.name),
        "rollouts",
    );
    let (base, base_path, base_trajectory) = alone(&robot, &free, &skill, &task)?;
    let placements = study::place_stacks(
        &robot,
        &free,
        &base,
        &task,
        &PlacementConfig {
            count: if args.quick { 4 } else { 40 },
            seed: args.seed,
            ..PlacementConfig::default()
        },
    )
    .with_context(|| format!("placing the cups on {}'s path", task_of.name))?;
    bar.finish_and_clear();
    let mut jobs = jobs_of(task_of, None, !args.quick);
    for p in &placements {
        jobs.extend(jobs_of(task_of, Some(p.index), !args.quick));
    }
    let setup = TaskSetup {
        task: task_of.name,
        skill_name: &demos.file,
        robot: &robot,
        kitchen: &shared.kitchen,
        script: &demos.script,
        skill: &skill,
        task_spec: task.clone(),
        placements: &placements,
        demo_path: &demo_path,
        base_path: Some(&base_path),
        base_trajectory: Some(&base_trajectory),
    };
    let bar = Progress::new(
        jobs.len() as u64,
        format!("{}: rollouts", task_of.name),
        "rollouts",
    );
    let logs = study_logs(args.logs);
    // The figure's rollouts keep their paths as they run.
    let kept = study::KeptPaths::new(placements.first().into_iter().flat_map(|p| {
        figures::figure_jobs(task_of, p.index)
            .into_iter()
            .map(|(_, job)| job.id(task_of.name))
    }));
    let results = study::run_jobs(
        &setup,
        &jobs,
        shard,
        &args.out,
        logs,
        &kept,
        &|r: &RolloutResult| {
            bar.inc(1);
            bar.set_message(r.id.clone());
        },
    )?;
    bar.finish_and_clear();
    let mut timings = Vec::new();
    if shard == Shard::ALL
        && let Some(p) = placements.first()
    {
        let bar = Progress::new(1, format!("{} (placement 0)", task_of.figure), "figures");
        let svg = figures::paths_figure(&setup, task_of, p, &results, &kept)?;
        experiments::files::write_atomic(
            &args
                .out
                .join("figures")
                .join(format!("{}.svg", task_of.figure)),
            svg.as_bytes(),
        )?;
        bar.finish_and_clear();
        // The loop budget: placement 0's SDC rollouts over the task's field (every point and
        // nearest point first over the robot field; nearest point first over the CDF) on
        // one thread, timed stage by stage.
        let nearest = match task_of.field {
            RobotField::Rdf => vec![false, true],
            RobotField::Cdf | RobotField::CdfNet | RobotField::CdfNetLever => vec![true],
        };
        let bar = Progress::new(
            nearest.len() as u64,
            format!("{}: timing the loop on one core", task_of.name),
            "rollouts",
        );
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
        for nearest_first in nearest {
            let job = Job {
                spec: RolloutSpec {
                    nearest_first,
                    field: task_of.field,
                    ..spec_of(Method::Sdc)
                },
                placement: Some(p.index),
            };
            let (result, rollout, _) = pool.install(|| study::run_job(&setup, &job))?;
            timings.push(figures::loop_timing(&result.id, &rollout));
            bar.inc(1);
        }
        bar.finish_and_clear();
    }
    Ok(TaskRun {
        results,
        placements,
        timings,
    })
}

/// `skill` alone on `stage` (the kitchen without cups) from `task`'s start, with the camera
/// seeded by `task`: the rollout, its TCP path and its TCP trajectory.
fn alone<F: fields::VectorField<7> + Sync>(
    robot: &Robot<'_>,
    stage: &Stage,
    skill: &F,
    task: &Task,
) -> Result<(study::Rollout, Vec<Point3<f64>>, fields::Trajectory)> {
    let panda = robot.panda;
    let camera = study::camera(panda, task.seed)?;
    let view = camera.self_view(panda, &stage.hulls)?;
    let base = study::run(
        robot,
        stage,
        &camera,
        &view,
        skill,
        task,
        &BASE_SPEC,
        &mut |_| {},
    )?;
    let path = base.tcp_path(panda)?;
    let trajectory = base.tcp_trajectory(panda)?;
    Ok((base, path, trajectory))
}

/// `--logs` as the study's choice.
fn study_logs(choice: LogChoice) -> study::Logs {
    match choice {
        LogChoice::All => study::Logs::All,
        LogChoice::Some => study::Logs::Some,
        LogChoice::None => study::Logs::None,
    }
}

/// Runs the study into `args.out`.
pub fn run(args: &BenchDishwasherArgs, root: &Path, cache: &Path) -> Result<()> {
    experiments::files::check_output_dir(&args.out)
        .with_context(|| format!("cannot write into {}", args.out.display()))?;
    let shard = match &args.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::ALL,
    };
    let panda = Panda::new();
    let meshes = RobotMeshes::new(&panda).context("loading the vendored collision meshes")?;
    let hulls = RobotHulls::new(&meshes)?;
    let kitchen = scene::Scene::from_spec(scene::kitchen::kitchen())?;
    // The robot's fields and the study's flow skills are made side by side where they are
    // not cached yet: a skill's training keeps about one core busy.
    let (fields, trained) = rayon::join(
        || -> Result<_> {
            let bar = Progress::new(
                meshes.links().len() as u64,
                "robot field (cached after the first fit)",
                "links",
            );
            let (rdf, _) = experiments::panda::fit_or_load(
                &panda,
                &meshes,
                &RdfConfig::default(),
                cache,
                |done, _| bar.set_position(done as u64),
            )?;
            bar.finish_and_clear();
            let (cdf, cdf_key) = crate::cdf::default_stored(&panda, &hulls, cache)?;
            let cdf_net = crate::cdf::distilled_net(
                &cdf,
                &cdf_key,
                &panda,
                &hulls,
                &distill_config(args.quick),
                cache,
                "the CDF network",
            )?;
            Ok((rdf, cdf, cdf_key, cdf_net))
        },
        || {
            use rayon::prelude::*;
            SKILLS.par_iter().try_for_each(|name| {
                load_skill(name, &panda, &hulls, &kitchen, root, cache, args.seed).map(|_| ())
            })
        },
    );
    let (rdf, cdf, cdf_key, cdf_net) = fields?;
    trained?;
    let shared = Shared {
        kitchen,
        panda,
        meshes,
        hulls,
        rdf,
        cdf,
        cdf_key,
        cdf_net,
    };
    let mut results = Vec::new();
    let mut timings = Vec::new();
    let mut plate_placements = Vec::new();
    let mut rack_placements = Vec::new();
    for task in &TASKS {
        let out = run_task(&shared, task, args, shard, root, cache)?;
        results.extend(out.results);
        timings.extend(out.timings);
        match task.name {
            "place-plate" => plate_placements = out.placements,
            _ => rack_placements = out.placements,
        }
    }
    // The paper's NCDS beside the flow skill on PLACE PLATE, among the same stacks.
    if !args.quick {
        results.extend(ncds::run_ncds(
            &shared,
            args,
            shard,
            root,
            cache,
            &plate_placements,
        )?);
    }
    // EMPTYING A DISHWASHER: PLACE PLATE, a reach, PLACE CUP, among PLACE PLATE's stacks.
    let (chained, left_out) =
        chain::run_emptying(&shared, args, shard, root, cache, &plate_placements)?;
    if left_out > 0 {
        eprintln!(
            "{}: {left_out} of PLACE PLATE's {} stacks do not stand in PLACE CUP's kitchen; \
             the chain runs without them",
            chain::CHAIN,
            plate_placements.len()
        );
    }
    results.extend(chained);
    // OPEN DISHWASHER WITH STACKED CUPS: GRASP DOORHANDLE, OPEN DOOR, a reach, PLACE PLATE
    // IN RACK, among PLACE PLATE IN RACK's stacks.
    let (chained, left_out) =
        opening::run_opening(&shared, args, shard, root, cache, &rack_placements)?;
    if left_out > 0 {
        eprintln!(
            "{}: {left_out} of PLACE PLATE IN RACK's {} stacks do not stand in every skill's \
             kitchen; the chain runs without them",
            opening::OPENING,
            rack_placements.len()
        );
    }
    results.extend(chained);
    results.sort_by(|a, b| a.id.cmp(&b.id));
    if shard == Shard::ALL {
        let robot = shared.robot();
        let bar = Progress::new(1, "perturbations", "studies");
        let perturbed =
            perturb::perturbations(&robot, &shared.kitchen, root, cache, args.seed, &args.out)?;
        bar.finish_and_clear();
        experiments::files::write_atomic(
            &args.out.join("perturbations.json"),
            serde_json::to_string_pretty(&perturbed)?.as_bytes(),
        )?;
        print!(
            "{}",
            reports::robot_study::perturbation_markdown(&perturbed)
        );
        let json = serde_json::to_string_pretty(&results)?;
        experiments::files::write_atomic(&args.out.join("results.json"), json.as_bytes())?;
        let rows = committed::results_rows(&results);
        let md = reports::robot_study::tables_markdown(&rows)
            + &reports::robot_chains::chains_markdown(&rows);
        experiments::files::write_atomic(&args.out.join("tables.md"), md.as_bytes())?;
        print!("{md}");
        let report = reports::robot_study::LoopReport {
            machine: crate::cpu_model(),
            timings,
        };
        experiments::files::write_atomic(
            &args.out.join("loop-timing.json"),
            serde_json::to_string_pretty(&report)?.as_bytes(),
        )?;
        let md = reports::robot_study::loop_markdown(&report.timings, &report.machine);
        experiments::files::write_atomic(&args.out.join("loop-timing.md"), md.as_bytes())?;
        print!("{md}");
    }
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

#[cfg(test)]
mod plan_tests;
