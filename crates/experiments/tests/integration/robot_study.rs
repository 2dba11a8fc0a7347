//! The robot study's execution on PLACE PLATE's script with a linear joint-space skill (so the
//! executed motion has a closed form) and a small robot field: the loop against the closed
//! form, the stacks' invariants by independent checks, determinism and resumption.

use std::sync::OnceLock;

use experiments::robot_study::{
    self as study, Job, Method, PlacementConfig, Robot, RolloutSpec, Solver, Stage, Task,
    TaskSetup, TrackerKind,
};
use fields::{LinearSystem, Matrix, Vector};
use kinematics_panda::{Panda, RdfConfig, RobotHulls, RobotMeshes, RobotSdf};
use nalgebra::Point3;
use scene::{Scene, SkillScript, kitchen};

pub(crate) struct Fixture {
    pub(crate) panda: Panda,
    pub(crate) meshes: RobotMeshes,
    pub(crate) hulls: RobotHulls,
    pub(crate) rdf: RobotSdf,
    pub(crate) kitchen: Scene,
    pub(crate) script: SkillScript,
    pub(crate) start: Vector<7>,
    pub(crate) goal: Vector<7>,
}

/// The rate (1/s) of the linear skill.
pub(crate) const RATE: f64 = 0.8;

pub(crate) fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let panda = Panda::new();
        let meshes = RobotMeshes::new(&panda).unwrap();
        let hulls = RobotHulls::new(&meshes).unwrap();
        let config = RdfConfig {
            n: 8,
            near_samples: 3_000,
            uniform_samples: 1_000,
            ..RdfConfig::default()
        };
        let (rdf, _) = RobotSdf::fit(&meshes, &config, |_, _| {}).unwrap();
        let kitchen = Scene::from_spec(kitchen::kitchen()).unwrap();
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(experiments::dishwasher::SKILLS_DIR);
        let skills = experiments::dishwasher::demonstrate_named(
            &dir,
            "place-plate",
            &panda,
            &hulls,
            &kitchen,
        )
        .unwrap();
        let s = &skills[0];
        let demo = &s.demos[0];
        Fixture {
            start: demo.q[0],
            goal: *demo.q.last().unwrap(),
            script: s.script.clone(),
            panda,
            meshes,
            hulls,
            rdf,
            kitchen,
        }
    })
}

pub(crate) fn robot(f: &Fixture) -> Robot<'_> {
    Robot {
        panda: &f.panda,
        meshes: &f.meshes,
        hulls: &f.hulls,
        rdf: &f.rdf,
        cdf: None,
        cdf_net: None,
        cdf_lever: None,
    }
}

pub(crate) fn skill(f: &Fixture) -> LinearSystem<7> {
    LinearSystem::new(-RATE * Matrix::<7>::identity(), f.goal).unwrap()
}

pub(crate) fn task(f: &Fixture) -> Task {
    Task {
        start: f.start,
        goal: f.goal,
        time_limit: 12.0,
        seed: 3,
        pushes: Vec::new(),
    }
}

/// A two-point stand-in for the demonstration's TCP path.
static DEMO_PATH: [Point3<f64>; 2] = [Point3::new(0.0, 0.0, 0.0), Point3::new(0.1, 0.0, 0.0)];

/// The task `t` of the linear skill, without stacks.
fn setup<'a>(
    f: &'a Fixture,
    r: &'a Robot<'a>,
    sk: &'a LinearSystem<7>,
    base_path: Option<&'a [Point3<f64>]>,
) -> TaskSetup<'a, LinearSystem<7>> {
    TaskSetup {
        task: "t",
        skill_name: "place-plate",
        robot: r,
        kitchen: &f.kitchen,
        script: &f.script,
        skill: sk,
        task_spec: task(f),
        placements: &[],
        demo_path: &DEMO_PATH,
        base_path,
        base_trajectory: None,
    }
}

pub(crate) fn spec(method: Method, tracker: TrackerKind) -> RolloutSpec {
    RolloutSpec {
        method,
        solver: Solver::Convex,
        nearest_first: false,
        attached: true,
        tracker,
        exact_cloud: false,
        field: study::RobotField::Rdf,
        support: false,
        tapered_fallback: false,
    }
}

fn run_free(spec: &RolloutSpec) -> study::Rollout {
    let f = fixture();
    let r = robot(f);
    let stage = Stage::new(&r, &f.kitchen, &f.script, &[]).unwrap();
    let camera = study::camera(&f.panda, 3).unwrap();
    let view = camera.self_view(&f.panda, &stage.hulls).unwrap();
    study::run(
        &r,
        &stage,
        &camera,
        &view,
        &skill(f),
        &task(f),
        spec,
        &mut |_| {},
    )
    .unwrap()
}

#[test]
fn the_ideal_tracker_executes_the_skill_integrated_over_each_period() {
    let f = fixture();
    let rollout = run_free(&spec(Method::Skill, TrackerKind::Ideal));
    // Ten Euler steps of 20 ms a period: the error to the goal shrinks by (1 − 0.02 k)^10.
    let factor = (1.0 - RATE * study::PERIOD / study::SUBSTEPS as f64).powi(study::SUBSTEPS as i32);
    for (j, c) in rollout.cycles.iter().enumerate() {
        let want = f.goal + (f.start - f.goal) * factor.powi(j as i32);
        let got = Vector::<7>::from(c.q);
        assert!((got - want).amax() < 1e-12, "cycle {j}: {got} vs {want}");
    }
    // The samples between lie on the chord, and the run stops at the goal's tolerance.
    let mid = &rollout.samples[study::TRACKER_SAMPLES / 2];
    let (a, b) = (
        Vector::<7>::from(rollout.cycles[0].q),
        Vector::<7>::from(rollout.cycles[0].reference),
    );
    assert!((Vector::<7>::from(mid.q) - (a + b) / 2.0).amax() < 1e-12);
    assert!(rollout.reached);
    assert!(rollout.goal_error_m <= study::GOAL_POSITION);
    assert!(rollout.goal_error_rad <= study::GOAL_ANGLE);
    // The truth leaves out the touched parts (PLACE PLATE's: the lower rack): the same as the
    // kitchen without that body's parts, with the held plate.
    assert_eq!(f.script.touches.len(), 1);
    assert_eq!(f.script.touches[0].part, "*");
    let r = robot(f);
    let stage = Stage::new(&r, &f.kitchen, &f.script, &[]).unwrap();
    let mut spec = stage.scene.spec().clone();
    for b in spec.bodies.iter_mut() {
        if b.name == f.script.touches[0].body {
            b.parts.clear();
        }
    }
    let without = Scene::from_spec(spec).unwrap();
    let posed = without.posed(&stage.state).unwrap();
    let base = f.panda.link("panda_link0").unwrap();
    let truth = workcell::SceneTruth::new(&without, &posed, &[base]).unwrap();
    for s in rollout.samples.iter().step_by(7) {
        let robot = stage
            .hulls
            .posed(&f.panda.forward_kinematics(&Vector::<7>::from(s.q)));
        let want = truth.clearance(&robot).unwrap().distance;
        assert!(
            (s.gamma_true - want).abs() < 1e-12,
            "{} vs {want}",
            s.gamma_true
        );
    }
    // The camera's filter kept none of the robot's points, and the map grew.
    assert!(rollout.cycles.iter().all(|c| c.robot_kept == 0));
    assert!(rollout.cycles.last().unwrap().map_points > 100);
}

#[test]
fn the_impedance_tracker_lags_the_ideal_one_and_both_reach_the_goal() {
    let ideal = run_free(&spec(Method::Skill, TrackerKind::Ideal));
    let lagging = run_free(&spec(Method::Skill, TrackerKind::Impedance));
    assert!(lagging.reached);
    // Behind after the first period (the reference is integrated from the measured state).
    let f = fixture();
    let gap = |r: &study::Rollout| (Vector::<7>::from(r.cycles[1].q) - f.goal).norm();
    assert!(gap(&lagging) > gap(&ideal));
    assert!(lagging.cycles.len() > ideal.cycles.len());
}

#[test]
fn stacks_are_hit_by_the_skill_alone_and_clear_of_the_ends_and_the_kitchen() {
    let f = fixture();
    let r = robot(f);
    let free = Stage::new(&r, &f.kitchen, &f.script, &[]).unwrap();
    let base = run_free(&spec(Method::Skill, TrackerKind::Impedance));
    let config = PlacementConfig {
        count: 3,
        seed: 5,
        ..PlacementConfig::default()
    };
    let placements = study::place_stacks(&r, &free, &base, &task(f), &config).unwrap();
    assert_eq!(placements.len(), 3);
    for p in &placements {
        // Independently: the kitchen with the stack, the skill's own samples against it.
        let stage = Stage::new(&r, &f.kitchen, &f.script, &[p.body()]).unwrap();
        let stack: Vec<usize> = (0..stage.truth.obstacles().len())
            .filter(|&k| stage.truth.name(k).0 == study::STACK)
            .collect();
        assert_eq!(stack.len(), p.levels + usize::from(p.stand > 0.0));
        let others: Vec<usize> = (0..stage.truth.obstacles().len())
            .filter(|k| !stack.contains(k))
            .collect();
        let against_stack = |q: &Vector<7>| {
            let robot = stage.hulls.posed(&f.panda.forward_kinematics(q));
            stage
                .truth
                .clearance_except(&robot, &others)
                .unwrap()
                .distance
        };
        let deepest = base
            .samples
            .iter()
            .map(|s| against_stack(&Vector::<7>::from(s.q)))
            .fold(f64::INFINITY, f64::min);
        assert!(deepest < 0.0 && (deepest - p.base_depth).abs() < 1e-12);
        assert!(against_stack(&f.start) >= config.clear_ends);
        assert!(against_stack(&f.goal) >= config.clear_ends);
        // Its bottom stands on a level surface: just below it the kitchen (or its stand).
        let below = Point3::new(p.at[0], p.at[1], p.at[2] - p.stand - 1e-4);
        let d = fields::DistanceField::distance(&stage.posed, &below.coords);
        assert!(d.abs() < 2e-4, "{d}");
        assert!((2..=5).contains(&p.levels) || p.stand == 0.0);
        // The stack stands in the kitchen it was drawn in, clear of the ends by the truth's
        // clearance; asked for more clearance than it has, or against a configuration of
        // the path that meets it, it does not.
        let ends = [f.start, f.goal];
        assert!(study::fits(&r, &free, p, &ends, config.clear_ends).unwrap());
        let least = against_stack(&f.start).min(against_stack(&f.goal));
        assert!(!study::fits(&r, &free, p, &ends, least + 1e-3).unwrap());
        assert!(study::fits(&r, &free, p, &ends, least - 1e-3).unwrap());
        let deep = base
            .samples
            .iter()
            .map(|s| Vector::<7>::from(s.q))
            .find(|q| against_stack(q) < 0.0)
            .unwrap();
        assert!(!study::fits(&r, &free, p, &[deep], 0.0).unwrap());
        // Nothing below it to stand on: far out of the kitchen.
        let away = study::Placement {
            at: [p.at[0] + 50.0, p.at[1], p.at[2]],
            ..*p
        };
        assert!(!study::fits(&r, &free, &away, &ends, 0.0).unwrap());
    }
    // Each placement draws from its own stream: a shorter run is a prefix.
    let two = study::place_stacks(
        &r,
        &free,
        &base,
        &task(f),
        &PlacementConfig { count: 2, ..config },
    )
    .unwrap();
    assert_eq!(two[..], placements[..2]);
}

#[test]
fn jobs_are_deterministic_and_a_rerun_reloads_their_results() {
    let f = fixture();
    let (r, sk) = (robot(f), skill(f));
    let setup = setup(f, &r, &sk, None);
    let jobs = [
        Job {
            spec: spec(Method::Sdc, TrackerKind::Impedance),
            placement: None,
        },
        Job {
            spec: spec(Method::Skill, TrackerKind::Ideal),
            placement: None,
        },
    ];
    let dir = tempfile::tempdir().unwrap();
    // The first job's path is kept as it runs.
    let keep = || study::KeptPaths::new([jobs[0].id(setup.task)]);
    let kept = keep();
    let first = study::run_jobs(
        &setup,
        &jobs,
        experiments::bench::Shard::ALL,
        dir.path(),
        study::Logs::All,
        &kept,
        &|_| {},
    )
    .unwrap();
    assert_eq!(
        std::fs::read_dir(dir.path().join("runs")).unwrap().count(),
        2
    );
    let (again, rollout, _) = study::run_job(&setup, &jobs[0]).unwrap();
    assert_eq!(
        std::fs::read_dir(dir.path().join("logs")).unwrap().count(),
        2
    );
    assert_eq!(again, first[0]);
    // The kept path is the rollout's own, once; the other job's was not wanted.
    let path = rollout.tcp_path(&f.panda).unwrap();
    assert!(path.len() > 10);
    assert_eq!(kept.take(&first[0].id), Some(path));
    assert_eq!(kept.take(&first[0].id), None);
    assert_eq!(kept.take(&first[1].id), None);
    // A result file that is there is read, not recomputed: a doctored one comes back.
    let path = study::result_path(dir.path(), &first[1].id);
    let mut doctored = first[1].clone();
    doctored.duration_s = 123.0;
    std::fs::write(&path, serde_json::to_string(&doctored).unwrap()).unwrap();
    let kept = keep();
    let reread = study::run_jobs(
        &setup,
        &jobs,
        experiments::bench::Shard::ALL,
        dir.path(),
        study::Logs::All,
        &kept,
        &|_| {},
    )
    .unwrap();
    assert_eq!(reread[1].duration_s, 123.0);
    assert_eq!(reread[0], first[0]);
    // A reloaded rollout did not run: no path is kept.
    assert_eq!(kept.take(&first[0].id), None);
}

#[test]
fn violations_count_the_samples_beyond_a_limit() {
    let f = fixture();
    let (limits, speeds) = (f.panda.limits(), f.panda.velocity_limits());
    let inside = study::Sample {
        t: 0.0,
        q: std::array::from_fn(|i| 0.5 * (limits[i][0] + limits[i][1])),
        qd: std::array::from_fn(|i| 0.9 * speeds[i]),
        gamma_true: 0.1,
    };
    let mut beyond = inside;
    beyond.q[3] = limits[3][1] + 1e-9;
    let mut fast = inside;
    fast.qd[6] = -1.0001 * speeds[6];
    let mut both = beyond;
    both.qd = fast.qd;
    assert_eq!(
        study::violations(&f.panda, &[inside, beyond, fast, both]),
        (2, 2)
    );
}

#[test]
fn a_rollouts_log_replays_the_robot_the_clouds_and_every_cycle() {
    let f = fixture();
    let (r, sk) = (robot(f), skill(f));
    let setup = setup(f, &r, &sk, Some(&DEMO_PATH));
    let job = Job {
        spec: spec(Method::Sddc, TrackerKind::Impedance),
        placement: None,
    };
    let (result, rollout, log) = study::run_job(&setup, &job).unwrap();
    let bytes = formats::scan_log::encode_scan(&log).unwrap();
    // Read back with the raw mcap crate.
    let messages: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .collect();
    fn on<'a>(
        messages: &'a [mcap::Message<'a>],
        topic: &'a str,
    ) -> impl Iterator<Item = &'a mcap::Message<'a>> {
        messages.iter().filter(move |m| m.channel.topic == topic)
    }
    let records: Vec<serde_json::Value> = on(&messages, study::CYCLE_TOPIC)
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    assert_eq!(records.len(), rollout.cycles.len());
    for (k, (rec, c)) in records.iter().zip(&rollout.cycles).enumerate() {
        let q: Vec<f64> = serde_json::from_value(rec["q"].clone()).unwrap();
        assert_eq!(q, c.q.to_vec());
        let g = rec["gamma_true"].as_f64().unwrap();
        assert_eq!(g, rollout.samples[k * study::TRACKER_SAMPLES].gamma_true);
    }
    // A transform and both clouds per cycle (and one more for the end), the held plate on
    // the TCP and the paths in the scene.
    assert!(on(&messages, "/tf").count() >= rollout.cycles.len());
    assert_eq!(
        on(&messages, "/camera/points").count(),
        on(&messages, "/tf").count()
    );
    let scene: serde_json::Value =
        serde_json::from_slice(&on(&messages, "/scene").next().unwrap().data).unwrap();
    let ids: Vec<&str> = scene["entities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_str().unwrap())
        .collect();
    for want in [
        "held/plate",
        "path/demonstration",
        "path/planned",
        "robot/panda_hand",
    ] {
        assert!(ids.contains(&want), "{want} missing from {ids:?}");
    }
    assert_eq!(log.metadata["rollout"], result.id);
}

#[test]
fn the_held_objects_samples_lie_on_its_surface() {
    let f = fixture();
    let samples = study::held_samples(&f.script, 64, 1).unwrap();
    assert_eq!(samples.len(), 64);
    let h = f.script.held.as_ref().unwrap();
    let solid = scene::Solid::from_spec("plate", &h.shape).unwrap();
    // Independently of `isometry`: translation after roll, pitch, yaw.
    let p = &h.tcp_from_object;
    let tcp_from_object = kinematics_panda::Pose::from_parts(
        nalgebra::Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), p.rpy[2])
            * nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::y_axis(), p.rpy[1])
            * nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::x_axis(), p.rpy[0]),
    );
    for s in &samples {
        let local = tcp_from_object.inverse_transform_point(s);
        let d = fields::DistanceField::distance(&solid, &local.coords);
        assert!(d.abs() < 1e-12, "{d}");
    }
    // Spread over the plate, not bunched: some on each face and some on the rim.
    let mut sides = [0usize; 3];
    for s in &samples {
        let z = tcp_from_object.inverse_transform_point(s).z;
        sides[if z > 0.0049 {
            0
        } else if z < -0.0049 {
            1
        } else {
            2
        }] += 1;
    }
    assert!(sides.iter().all(|&n| n > 0), "{sides:?}");
}

#[test]
fn the_measured_rate_of_an_exponentially_forgotten_push_is_its_exponent() {
    // Two synthetic rollouts at the tracker's rate: the unpushed one at rest at the start, the
    // pushed one off by 0.2 e^{−1.5 (t − 1)} rad in joint 4 from the push at 1 s on.
    let f = fixture();
    let dt = study::PERIOD / study::TRACKER_SAMPLES as f64;
    let sample = |i: usize, off: f64| {
        let mut q: [f64; 7] = f.start.into();
        q[3] += off;
        study::Sample {
            t: i as f64 * dt,
            q,
            qd: [0.0; 7],
            gamma_true: 0.05,
        }
    };
    let rollout = |samples: Vec<study::Sample>| study::Rollout {
        samples,
        cycles: Vec::new(),
        reached: true,
        goal_error_m: 0.0,
        goal_error_rad: 0.0,
        stopped: None,
        timings: Vec::new(),
        followed: None,
    };
    let n = 600;
    let base = rollout((0..n).map(|i| sample(i, 0.0)).collect());
    let pushed = rollout(
        (0..n)
            .map(|i| {
                let t = i as f64 * dt;
                sample(
                    i,
                    if t > 1.0 {
                        0.2 * (-1.5 * (t - 1.0)).exp()
                    } else {
                        0.0
                    },
                )
            })
            .collect(),
    );
    let push = study::Push {
        at: 1.0,
        kind: study::PushKind::Joint { joint: 3, rad: 0.2 },
    };
    let (series, rec) = study::compare(&f.panda, &base, &pushed, &[push]).unwrap();
    assert_eq!(series.len(), n);
    let r = &rec[0];
    assert!(
        (r.measured_rate.unwrap() - 1.5).abs() < 1e-9,
        "{:?}",
        r.measured_rate
    );
    assert!((r.joint_distance - 0.2 * (-1.5 * dt).exp()).abs() < 1e-9);
    // Back within 1 cm of the TCP for good: independently, the last sample at or beyond it.
    let last_far = series.iter().rposition(|s| s.tcp_distance >= 0.01).unwrap();
    let want = series[last_far + 1].t - 1.0;
    assert!((r.back_within_1cm_s.unwrap() - want).abs() < 1e-12);
    assert_eq!(r.d_min_true, 0.05);
    // The push itself: one joint, by its amount.
    let q = push.apply(&f.panda, &f.start).unwrap();
    let mut want = f.start;
    want[3] += 0.2;
    assert_eq!(q, want);
}

#[test]
fn a_tcp_push_moves_the_tcp_by_its_offset_and_keeps_its_orientation() {
    let f = fixture();
    let push = study::Push {
        at: 0.0,
        kind: study::PushKind::Tcp {
            offset: [0.0, 0.05, -0.02],
        },
    };
    let q = push.apply(&f.panda, &f.start).unwrap();
    let tcp = f.panda.link("panda_hand_tcp").unwrap();
    let (a, b) = (
        *f.panda.forward_kinematics(&f.start).get(tcp),
        *f.panda.forward_kinematics(&q).get(tcp),
    );
    let moved = b.translation.vector - a.translation.vector;
    assert!(
        (moved - nalgebra::Vector3::new(0.0, 0.05, -0.02)).norm() < 1e-7,
        "{moved}"
    );
    assert!(a.rotation.angle_to(&b.rotation) < 1e-7);
    // A bad joint index is an error.
    let bad = study::Push {
        at: 0.0,
        kind: study::PushKind::Joint { joint: 7, rad: 0.1 },
    };
    assert!(bad.apply(&f.panda, &f.start).is_err());
}

#[test]
fn the_exact_cloud_is_the_kitchens_surface_from_the_start() {
    let f = fixture();
    let r = robot(f);
    let mut stage = Stage::new(&r, &f.kitchen, &f.script, &[]).unwrap();
    // Coarse, so the test stays short (the study samples every 1.5 cm).
    stage.exact_spacing = 0.05;
    let camera = study::camera(&f.panda, 3).unwrap();
    let view = camera.self_view(&f.panda, &stage.hulls).unwrap();
    let spec = RolloutSpec {
        exact_cloud: true,
        ..spec(Method::Skill, TrackerKind::Ideal)
    };
    let mut worst: f64 = 0.0;
    let mut frames = 0;
    let rollout = study::run(
        &r,
        &stage,
        &camera,
        &view,
        &skill(f),
        &task(f),
        &spec,
        &mut |v| {
            frames += v.points.len();
            // The first cycle's cloud (it never changes).
            if v.cycle.t == 0.0 {
                for p in v.cloud {
                    worst =
                        worst.max(fields::DistanceField::distance(&stage.posed, &p.coords).abs());
                }
            }
        },
    )
    .unwrap();
    // No camera frame, a map that never changes, and every point on the kitchen's surface.
    assert_eq!(frames, 0);
    let first = rollout.cycles[0].map_points;
    assert!(first > 1000, "{first}");
    assert!(rollout.cycles.iter().all(|c| c.map_points == first));
    assert!(worst < 1e-9, "{worst}");
}

#[test]
fn the_avoidance_asks_the_moving_links_and_the_pedestal_does_not_hide_the_kitchen() {
    let f = fixture();
    let r = robot(f);
    let stage = Stage::new(&r, &f.kitchen, &f.script, &[]).unwrap();
    let base = f.panda.link("panda_link0").unwrap();
    assert_eq!(stage.base(), base);
    // The camera's filter keeps the base (its points are the robot's own); the avoidance not.
    assert!(stage.rdf_held.links().iter().any(|l| l.link == base));
    for attached in [false, true] {
        assert!(
            stage
                .robot_field(attached)
                .links()
                .iter()
                .all(|l| l.link != base)
        );
    }
    assert_eq!(
        stage.robot_field(true).attached().len(),
        stage.rdf_held.attached().len()
    );
    // The pedestal top a centimetre below the base (where the study's maps had it) and a
    // point 6 cm or more from every moving link: over the whole robot the
    // pedestal is the nearest, with a gradient no motion can follow.
    let poses = f.panda.forward_kinematics(&f.start);
    let far = (0..20)
        .map(|i| Point3::new(0.3 + 0.05 * f64::from(i), 0.3, 0.4))
        .find(|p| stage.robot_field(true).query(&f.panda, &poses, p).distance > 0.06)
        .expect("a point clear of the arm");
    let cloud = [Point3::new(0.026, -0.114, -0.01), far];
    let (_, whole) = stage
        .rdf_held
        .cloud_query(&f.panda, &poses, &cloud)
        .unwrap();
    assert_eq!(whole.link, base);
    assert_eq!(whole.grad_q.norm(), 0.0);
    let (_, moving) = stage
        .robot_field(true)
        .cloud_query(&f.panda, &poses, &cloud)
        .unwrap();
    assert_ne!(moving.link, base);
    assert!(moving.distance > whole.distance);
    assert!(moving.grad_q.norm() > 0.01, "{:?}", moving.grad_q);
}
