//! `cargo xtask bench-dishwasher`: the robot study in the simulated kitchen (issue 24). This
//! part runs Fig. 11's experiment: PLACE PLATE with a stack of cups at seeded placements on
//! its path, the skill alone against SDC and SDDC over the robot field with the plate's field
//! attached and not, on the live camera cloud, followed by the impedance tracker.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use experiments::bench::Shard;
use experiments::robot_study::{
    self as study, Job, Method, PlacementConfig, Robot, RolloutResult, RolloutSpec, Solver, Stage,
    Task, TaskSetup, TrackerKind,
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
    /// 4 placements instead of 40.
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

/// The task of this part: PLACE PLATE among stacked cups (EMPTYING A DISHWASHER's first skill).
const TASK: &str = "place-plate";

/// The rollouts of one placement (`None`: the kitchen alone): the skill alone, and SDC and
/// SDDC with the plate's field attached and not (Convex flow, every point, impedance
/// tracker); with the object's field, the ablations: Euler and RK4 flows, nearest point
/// first, the ideal tracker, the exact surface-sampled cloud.
pub fn jobs_of(placement: Option<usize>) -> Vec<Job> {
    let base = RolloutSpec {
        method: Method::Skill,
        solver: Solver::Convex,
        nearest_first: false,
        attached: true,
        tracker: TrackerKind::Impedance,
        exact_cloud: false,
    };
    let mut specs = vec![base];
    for method in [Method::Sdc, Method::Sddc] {
        let m = RolloutSpec { method, ..base };
        specs.push(m);
        specs.push(RolloutSpec {
            attached: false,
            ..m
        });
        specs.push(RolloutSpec {
            solver: Solver::Euler,
            ..m
        });
        specs.push(RolloutSpec {
            solver: Solver::Rk4,
            ..m
        });
        specs.push(RolloutSpec {
            nearest_first: true,
            ..m
        });
        specs.push(RolloutSpec {
            tracker: TrackerKind::Ideal,
            ..m
        });
        specs.push(RolloutSpec {
            exact_cloud: true,
            ..m
        });
    }
    specs
        .into_iter()
        .map(|spec| Job { spec, placement })
        .collect()
}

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
    let first = demos.demos.first().context("no demonstration")?;
    let tcp = panda.link("panda_hand_tcp")?;
    let demo_path = first
        .q
        .iter()
        .map(|q| Point3::from(panda.forward_kinematics(q).get(tcp).translation.vector))
        .collect();
    let task = Task {
        start: first.q[0],
        goal: skill.attractor(),
        time_limit: 2.0 * first.times.last().copied().unwrap_or(10.0) + 5.0,
        seed,
        pushes: Vec::new(),
    };
    Ok(Loaded {
        demos,
        skill,
        task,
        demo_path,
    })
}

/// The pushes of Fig. 12 (PLACE PLATE IN RACK: 0.3 rad of joint 7, then 5 cm of the TCP
/// sideways) and Fig. 15 (MOVE SINE: the TCP push alone), at the paper's moments scaled to the
/// demonstration's duration `duration` (10 s and 21 s of a 30 s task).
pub fn pushes_of(skill: &str, duration: f64) -> Vec<study::Push> {
    let joint = study::Push {
        at: duration * 10.0 / 30.0,
        kind: study::PushKind::Joint { joint: 6, rad: 0.3 },
    };
    let tcp = |at| study::Push {
        at,
        kind: study::PushKind::Tcp {
            offset: [0.0, 0.05, 0.0],
        },
    };
    if skill == "move-sine" {
        vec![tcp(duration * 0.4)]
    } else {
        vec![joint, tcp(duration * 21.0 / 30.0)]
    }
}

/// The perturbation study: per skill and method (the skill alone, SDC with the object's
/// field) in the kitchen without cups, the pushed rollout against the unpushed one; writes
/// `figures/perturb-<skill>-<method>.svg` and returns the reports.
fn perturbations(
    robot: &Robot,
    kitchen: &scene::Scene,
    root: &Path,
    cache: &Path,
    seed: u64,
    out: &Path,
) -> Result<Vec<reports::robot_study::PerturbationReport>> {
    let mut reports_out = Vec::new();
    for name in ["place-plate-in-rack", "move-sine"] {
        let loaded = load_skill(name, robot.panda, robot.hulls, kitchen, root, cache, seed)?;
        let duration = loaded.demos.demos[0].times.last().copied().unwrap_or(10.0);
        let stage = Stage::new(robot, kitchen, &loaded.demos.script, &[])?;
        let camera = study::camera(robot.panda, seed)?;
        let view = camera.self_view(robot.panda, &stage.hulls)?;
        let pushes = pushes_of(name, duration);
        for method in [Method::Skill, Method::Sdc] {
            let spec = RolloutSpec {
                method,
                ..jobs_of(None)[0].spec
            };
            let run = |task: &Task| {
                study::run(
                    robot,
                    &stage,
                    &camera,
                    &view,
                    &loaded.skill,
                    task,
                    &spec,
                    &mut |_| {},
                )
            };
            let calm = run(&loaded.task)?;
            let pushed_task = Task {
                pushes: pushes.clone(),
                ..loaded.task.clone()
            };
            let pushed = run(&pushed_task)?;
            let (series, recoveries) = study::compare(robot.panda, &calm, &pushed, &pushes)?;
            let every = |f: fn(&study::SeriesPoint) -> f64| -> Vec<(f64, f64)> {
                series.iter().step_by(2).map(|p| (p.t, f(p))).collect()
            };
            let svg = reports::plot::lines_svg(
                "t (s)",
                &[
                    reports::plot::LinePanel {
                        title: format!(
                            "{}, {}: distance to the unpushed rollout",
                            loaded.demos.script.name,
                            method.name()
                        ),
                        y_label: "distance".into(),
                        log: true,
                        series: vec![
                            ("joints (rad)".into(), every(|p| p.joint_distance)),
                            ("TCP (m)".into(), every(|p| p.tcp_distance)),
                        ],
                    },
                    reports::plot::LinePanel {
                        title: "the pushed rollout's TCP speed".into(),
                        y_label: "speed".into(),
                        log: false,
                        series: vec![
                            ("linear (m/s)".into(), every(|p| p.tcp_speed)),
                            ("angular (rad/s)".into(), every(|p| p.angular_speed)),
                        ],
                    },
                ],
                &pushes.iter().map(|p| p.at).collect::<Vec<_>>(),
            )?;
            let path = out
                .join("figures")
                .join(format!("perturb-{name}-{}.svg", method.name()));
            experiments::files::write_atomic(&path, svg.as_bytes())?;
            reports_out.push(reports::robot_study::PerturbationReport {
                skill: name.to_string(),
                method: method.name().to_string(),
                claimed_rate: fields::ContractiveSystem::claimed_rate(&loaded.skill),
                recoveries: recoveries
                    .iter()
                    .map(|r| reports::robot_study::RecoveryRow {
                        push: match r.push.kind {
                            study::PushKind::Joint { joint, rad } => {
                                format!("joint {} by {rad} rad", joint + 1)
                            }
                            study::PushKind::Tcp { offset } => format!(
                                "TCP by {:.0} cm",
                                100.0 * nalgebra::Vector3::from(offset).norm()
                            ),
                        },
                        at_s: r.push.at,
                        joint_distance: r.joint_distance,
                        tcp_distance: r.tcp_distance,
                        measured_rate: r.measured_rate,
                        back_within_1cm_s: r.back_within_1cm_s,
                        d_min_true: r.d_min_true,
                    })
                    .collect(),
                reached: pushed.reached,
                final_tcp_distance: series.last().map_or(f64::NAN, |p| p.tcp_distance),
                durations_s: [calm.duration(), pushed.duration()],
            });
        }
    }
    Ok(reports_out)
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
    let kitchen = scene::Scene::from_spec(scene::kitchen::kitchen())?;
    let Loaded {
        demos,
        skill,
        task,
        demo_path,
    } = load_skill(TASK, &panda, &hulls, &kitchen, root, cache, args.seed)?;
    let robot = Robot {
        panda: &panda,
        meshes: &meshes,
        hulls: &hulls,
        rdf: &rdf,
    };
    // The skill alone in the kitchen without cups: the path the cups are put on.
    let bar = Progress::new(1, "the skill alone, placing the cups", "rollouts");
    let free = Stage::new(&robot, &kitchen, &demos.script, &[])?;
    let camera = study::camera(&panda, args.seed)?;
    let view = camera.self_view(&panda, &free.hulls)?;
    let base = study::run(
        &robot,
        &free,
        &camera,
        &view,
        &skill,
        &task,
        &jobs_of(None)[0].spec,
        &mut |_| {},
    )?;
    let base_path = base.tcp_path(&panda)?;
    let base_trajectory = base.tcp_trajectory(&panda)?;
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
    )?;
    bar.finish_and_clear();
    let mut jobs = jobs_of(None);
    for p in &placements {
        jobs.extend(jobs_of(Some(p.index)));
    }
    let setup = TaskSetup {
        task: TASK,
        skill_name: &demos.file,
        robot: &robot,
        kitchen: &kitchen,
        script: &demos.script,
        skill: &skill,
        task_spec: task.clone(),
        placements: &placements,
        demo_path: &demo_path,
        base_path: Some(&base_path),
        base_trajectory: Some(&base_trajectory),
    };
    let bar = Progress::new(jobs.len() as u64, "rollouts", "rollouts");
    let logs = match args.logs {
        LogChoice::All => study::Logs::All,
        LogChoice::Some => study::Logs::Some,
        LogChoice::None => study::Logs::None,
    };
    let mut results = study::run_jobs(
        &setup,
        &jobs,
        shard,
        &args.out,
        logs,
        &|r: &RolloutResult| {
            bar.inc(1);
            bar.set_message(r.id.clone());
        },
    )?;
    bar.finish_and_clear();
    results.sort_by(|a, b| a.id.cmp(&b.id));
    if shard == Shard::ALL {
        if let Some(p) = placements.first() {
            let bar = Progress::new(1, "Fig. 11 (placement 0)", "figures");
            let svg = fig11(&setup, p)?;
            experiments::files::write_atomic(
                &args.out.join("figures").join("fig11.svg"),
                svg.as_bytes(),
            )?;
            bar.finish_and_clear();
        }
        let bar = Progress::new(1, "perturbations", "studies");
        let perturbed = perturbations(&robot, &kitchen, root, cache, args.seed, &args.out)?;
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
        let md = reports::robot_study::tables_markdown(&results_rows(&results));
        experiments::files::write_atomic(&args.out.join("tables.md"), md.as_bytes())?;
        print!("{md}");
        // The loop budget: placement 0's SDC rollouts (every point, nearest point first) on
        // one thread, timed stage by stage.
        let bar = Progress::new(2, "timing the loop on one core", "rollouts");
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
        let mut timings = Vec::new();
        for nearest_first in [false, true] {
            let job = Job {
                spec: RolloutSpec {
                    method: Method::Sdc,
                    nearest_first,
                    ..jobs_of(None)[0].spec
                },
                placement: placements.first().map(|p| p.index),
            };
            let (result, rollout, _) = pool.install(|| study::run_job(&setup, &job))?;
            timings.push(loop_timing(&result.id, &rollout.timings));
            bar.inc(1);
        }
        bar.finish_and_clear();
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

/// Fig. 11 in simulation: at placement `p`, the TCP paths of the skill alone, of SDC without
/// and with the plate's field and of SDDC with it, each beside the first demonstration's,
/// over the kitchen with the stack of cups, from above and from the side.
fn fig11(setup: &TaskSetup<'_, skill_flow::FlowSkill<7>>, p: &study::Placement) -> Result<String> {
    let stage = Stage::new(setup.robot, setup.kitchen, setup.script, &[p.body()])?;
    let base = jobs_of(Some(p.index))[0].spec;
    let cases = [
        ("the skill alone", RolloutSpec { ..base }),
        (
            "SDC, the plate's field off",
            RolloutSpec {
                method: Method::Sdc,
                attached: false,
                ..base
            },
        ),
        (
            "SDC, the plate's field on",
            RolloutSpec {
                method: Method::Sdc,
                ..base
            },
        ),
        (
            "SDDC, the plate's field on",
            RolloutSpec {
                method: Method::Sddc,
                ..base
            },
        ),
    ];
    let mut names = Vec::new();
    let mut paths = Vec::new();
    for (name, spec) in cases {
        let job = Job {
            spec,
            placement: Some(p.index),
        };
        let (result, rollout, _) = study::run_job(setup, &job)?;
        names.push(format!(
            "{name}: {} (D_min true {:.0} mm)",
            if result.success { "success" } else { "failure" },
            1e3 * result.d_min_true
        ));
        paths.push(rollout.tcp_path(setup.robot.panda)?);
    }
    let panels: Vec<reports::scene_view::DemoPanel<'_>> = names
        .iter()
        .zip(paths)
        .map(|(name, path)| reports::scene_view::DemoPanel {
            name,
            posed: &stage.posed,
            paths: vec![setup.demo_path.to_vec(), path],
        })
        .collect();
    reports::scene_view::demos_svg(
        &format!(
            "PLACE PLATE around {} stacked cups (placement {}): the first demonstration and the executed TCP path",
            p.levels, p.index
        ),
        &panels,
    )
}

/// A rollout's cycle timings as the report's stages.
fn loop_timing(id: &str, t: &[study::CycleTiming]) -> reports::robot_study::LoopTiming {
    use reports::robot_study::StageTime;
    let of = |f: fn(&study::CycleTiming) -> f64| t.iter().map(f).collect::<Vec<f64>>();
    reports::robot_study::LoopTiming {
        rollout: id.to_string(),
        cycles: t.len(),
        max_cloud: t.iter().map(|c| c.cloud_points).max().unwrap_or(0),
        stages: vec![
            StageTime::of("camera frame (212 × 120)", &of(|c| c.frame_ms)),
            StageTime::of("filter and merge", &of(|c| c.filter_merge_ms)),
            StageTime::of(
                "avoidance cloud (and nearest point's tree)",
                &of(|c| c.cloud_ms),
            ),
            StageTime::of("SDC over the period (10 steps)", &of(|c| c.control_ms)),
            StageTime::of("the whole cycle", &of(|c| c.total_ms())),
        ],
    }
}

/// The committed results of the study (from `tables --from-dishwasher`).
pub const COMMITTED_RESULTS: &str = "docs/benchmarks/dishwasher-results.json";
/// The committed loop timing.
pub const COMMITTED_LOOP: &str = "docs/benchmarks/dishwasher-loop.json";
/// The committed perturbations.
pub const COMMITTED_PERTURBATIONS: &str = "docs/benchmarks/dishwasher-perturbations.json";
/// The page rendered from them.
pub const COMMITTED_TABLES: &str = "docs/benchmarks/dishwasher-tables.md";

/// The page of the committed results (and loop timing, if committed), or `None` without
/// committed results.
pub fn committed_page(root: &Path) -> Result<Option<(String, usize)>> {
    let path = root.join(COMMITTED_RESULTS);
    if !path.exists() {
        return Ok(None);
    }
    let read =
        |p: &Path| std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()));
    let results: Vec<RolloutResult> = serde_json::from_str(&read(&path)?)
        .with_context(|| format!("parsing {}", path.display()))?;
    let loop_path = root.join(COMMITTED_LOOP);
    let timing: Option<reports::robot_study::LoopReport> = if loop_path.exists() {
        Some(
            serde_json::from_str(&read(&loop_path)?)
                .with_context(|| format!("parsing {}", loop_path.display()))?,
        )
    } else {
        None
    };
    let perturb_path = root.join(COMMITTED_PERTURBATIONS);
    let perturbed: Vec<reports::robot_study::PerturbationReport> = if perturb_path.exists() {
        serde_json::from_str(&read(&perturb_path)?)
            .with_context(|| format!("parsing {}", perturb_path.display()))?
    } else {
        Vec::new()
    };
    let page = reports::robot_study::page(
        "The dishwasher study: tables (`cargo xtask bench-dishwasher`)",
        &results_rows(&results),
        &perturbed,
        timing.as_ref(),
    );
    Ok(Some((page, results.len())))
}

/// Copies a `bench-dishwasher` output directory's results and loop timing into the committed
/// files.
pub fn commit_results(root: &Path, dir: &Path) -> Result<()> {
    for (from, to) in [
        ("results.json", COMMITTED_RESULTS),
        ("loop-timing.json", COMMITTED_LOOP),
        ("perturbations.json", COMMITTED_PERTURBATIONS),
    ] {
        let text = std::fs::read_to_string(dir.join(from))
            .with_context(|| format!("reading {}", dir.join(from).display()))?;
        experiments::files::write_atomic(&root.join(to), text.as_bytes())?;
    }
    Ok(())
}

/// The results as the report's rows.
fn results_rows(results: &[RolloutResult]) -> Vec<reports::robot_study::Row> {
    results
        .iter()
        .map(|r| reports::robot_study::Row {
            task: r.task.clone(),
            method: r.method.name().to_string(),
            attached: r.job.spec.attached,
            solver: r.solver.name().to_string(),
            nearest_first: r.job.spec.nearest_first,
            ideal_tracker: r.job.spec.tracker == TrackerKind::Ideal,
            exact_cloud: r.job.spec.exact_cloud,
            obstacle: r.placement.is_some(),
            success: r.success,
            collision_free: r.collision_free,
            reached: r.reached,
            d_min_true: r.d_min_true,
            goal_error_m: r.goal_error_m,
            dtwd_demo_m: r.dtwd_demo_m,
            rfc: r.rfc,
            mj: r.mj,
            vm: r.vm,
            duration_s: r.duration_s,
        })
        .collect()
}
