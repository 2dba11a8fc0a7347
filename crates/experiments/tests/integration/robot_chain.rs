//! A chain of skills on PLACE PLATE's stage with linear joint-space skills (there and back):
//! each skill starts where the one before left the arm, the map is carried over or started
//! afresh, the chain's result is its skills' joined, and it stops at a skill that does not
//! arrive. And the barrier's compact support: beyond it, SDC is the skill alone.

use experiments::robot_study::{
    self as study, Chain, ChainJob, Job, Method, RolloutSpec, Segment, Stage, Task, TrackerKind,
};
use fields::{LinearSystem, Matrix};
use nalgebra::Point3;

use crate::robot_fields::cups_beyond_the_hand;
use crate::robot_study::{RATE, fixture, robot, skill, spec, task};

/// A two-point stand-in for a demonstration's TCP path.
fn demo() -> Vec<Point3<f64>> {
    vec![Point3::new(0.0, 0.0, 0.0), Point3::new(0.1, 0.0, 0.0)]
}

fn chain_job(keep_map: bool) -> ChainJob {
    ChainJob {
        job: Job {
            spec: spec(Method::Skill, TrackerKind::Ideal),
            placement: None,
        },
        keep_map,
    }
}

#[test]
fn a_chain_hands_each_skill_the_arm_and_the_map_the_one_before_left() {
    let f = fixture();
    let r = robot(f);
    let there = skill(f);
    let back = LinearSystem::new(-RATE * Matrix::<7>::identity(), f.start).unwrap();
    let segments = |first_limit: f64| {
        vec![
            Segment {
                name: "there".into(),
                script: f.script.clone(),
                skill: &there,
                goal: f.goal,
                time_limit: first_limit,
                demo_path: demo(),
                follow: None,
                forget: Vec::new(),
                stacked: true,
            },
            Segment {
                name: "back".into(),
                script: f.script.clone(),
                skill: &back,
                goal: f.start,
                time_limit: 12.0,
                demo_path: demo(),
                follow: None,
                forget: Vec::new(),
                stacked: true,
            },
        ]
    };
    let chain = Chain {
        name: "c",
        robot: &r,
        kitchen: &f.kitchen,
        segments: segments(12.0),
        start: f.start,
        seed: 3,
        placements: &[],
    };
    let kept = study::run_chain(&chain, &chain_job(true), study::Logs::None).unwrap();
    let fresh = study::run_chain(&chain, &chain_job(false), study::Logs::None).unwrap();
    let [a, b] = &kept.rollouts[..] else {
        panic!("{} rollouts", kept.rollouts.len())
    };
    // The second skill starts where the first left the arm.
    assert_eq!(b.samples[0].q, a.samples.last().unwrap().q);
    // The first skill's rollout is the skill's own, run alone from the chain's start.
    let stage = Stage::new(&r, &f.kitchen, &f.script, &[]).unwrap();
    let camera = study::camera(&f.panda, 3).unwrap();
    let view = camera.self_view(&f.panda, &stage.hulls).unwrap();
    let alone = study::run(
        &r,
        &stage,
        &camera,
        &view,
        &there,
        &task(f),
        &chain_job(true).job.spec,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(alone.samples, a.samples);
    // The map carried over holds more than the second skill's first frame alone.
    let first_kept = b.cycles[0].map_points;
    let first_fresh = fresh.rollouts[1].cycles[0].map_points;
    assert!(first_kept >= a.cycles.last().unwrap().map_points);
    assert!(first_fresh < first_kept, "{first_fresh} vs {first_kept}");
    // The chain's result is its skills' joined.
    let res = &kept.result;
    assert_eq!(res.segments.len(), 2);
    assert!(res.segments.iter().all(|s| s.reached), "{:?}", res.segments);
    assert_eq!(
        res.chain.success,
        res.segments.iter().all(|s| s.success),
        "{res:?}"
    );
    assert!(res.chain.reached);
    let d_min = res
        .segments
        .iter()
        .map(|s| s.d_min_true)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(res.chain.d_min_true, d_min);
    let total: f64 = res.segments.iter().map(|s| s.duration_s).sum();
    assert!((res.chain.duration_s - total).abs() < 1e-9);
    assert_eq!(
        study::join(&kept.rollouts, true).samples.len(),
        a.samples.len() + b.samples.len() - 1
    );
    assert!(!res.chain.fresh_map && fresh.result.chain.fresh_map);
    assert_eq!(res.segments[1].task, study::segment_task("c", 2, "back"));
    // Run among jobs, the chain's result is the same and its joined path is kept.
    let dir = tempfile::tempdir().unwrap();
    let paths = study::KeptPaths::new([chain_job(true).id("c")]);
    let ran = study::run_chains(
        &chain,
        &[chain_job(true)],
        experiments::bench::Shard::ALL,
        dir.path(),
        study::Logs::None,
        &paths,
        &|_| {},
    )
    .unwrap();
    assert_eq!(ran, std::slice::from_ref(&kept.result));
    let joined = study::join(&kept.rollouts, true)
        .tcp_path(&f.panda)
        .unwrap();
    assert_eq!(paths.take(&chain_job(true).id("c")), Some(joined));
    // Reloaded from its file, and not when the chain under the same name has other skills.
    let again = |chain: &Chain| {
        study::run_chains(
            chain,
            &[chain_job(true)],
            experiments::bench::Shard::ALL,
            dir.path(),
            study::Logs::None,
            &study::KeptPaths::new([]),
            &|_| {},
        )
        .unwrap()
    };
    assert_eq!(again(&chain), std::slice::from_ref(&kept.result));
    let first_only = Chain {
        segments: segments(60.0).into_iter().take(1).collect(),
        ..chain
    };
    assert_eq!(first_only.skills(), kept.result.segments[0].skill);
    let rerun = again(&first_only);
    assert_eq!(rerun[0].segments.len(), 1);
    assert_eq!(rerun[0].chain.skill, first_only.skills());
    assert_ne!(rerun[0].chain.skill, kept.result.chain.skill);
    // A first skill that cannot arrive in time ends the chain there.
    let short = Chain {
        segments: segments(0.4),
        ..chain
    };
    let stopped = study::run_chain(&short, &chain_job(true), study::Logs::None).unwrap();
    assert_eq!(stopped.result.segments.len(), 1);
    assert!(!stopped.result.chain.reached && !stopped.result.chain.success);
    // A chain of no skills is refused, naming the chain.
    let empty = Chain {
        segments: Vec::new(),
        ..short
    };
    let e = study::run_chain(&empty, &chain_job(true), study::Logs::None)
        .err()
        .expect("an empty chain is refused");
    assert!(e.to_string().contains("no skills"), "{e}");
}

#[test]
fn beyond_the_support_sdc_is_the_skill_alone() {
    let f = fixture();
    let r = robot(f);
    // The avoidance sees one stack of cups 40 cm beyond the hand, sampled exactly.
    let stage = cups_beyond_the_hand(f, &r);
    let camera = study::camera(&f.panda, 3).unwrap();
    let view = camera.self_view(&f.panda, &stage.hulls).unwrap();
    let short = Task {
        time_limit: 0.6,
        ..task(f)
    };
    let go = |method, support| {
        let spec = RolloutSpec {
            exact_cloud: true,
            support,
            ..spec(method, TrackerKind::Ideal)
        };
        study::run(
            &r,
            &stage,
            &camera,
            &view,
            &skill(f),
            &short,
            &spec,
            &mut |_| {},
        )
        .unwrap()
    };
    let alone = go(Method::Skill, false);
    let cut = go(Method::Sdc, true);
    let whole = go(Method::Sdc, false);
    assert_eq!(cut.cycles.len(), alone.cycles.len());
    let mut moved: f64 = 0.0;
    for ((c, a), w) in cut.cycles.iter().zip(&alone.cycles).zip(&whole.cycles) {
        // Every Γ the avoidance saw lies beyond the support, where the barrier is zero.
        assert!(c.gamma > study::SUPPORT[1], "{}", c.gamma);
        for i in 0..7 {
            assert!(
                (c.reference[i] - a.reference[i]).abs() < 1e-12,
                "{c:?} vs {a:?}"
            );
            moved = moved.max((w.reference[i] - a.reference[i]).abs());
        }
    }
    // Without the support the same flow moves the references.
    assert!(moved > 1e-6, "{moved}");
}

#[test]
fn a_stack_put_in_place_at_a_hand_off_is_not_there_before_it() {
    let f = fixture();
    let r = robot(f);
    let there = skill(f);
    let back = LinearSystem::new(-RATE * Matrix::<7>::identity(), f.start).unwrap();
    // A stack on the hand at the first skill's goal: absent during it, there from the second.
    let tcp = f
        .panda
        .forward_kinematics(&f.goal)
        .get(f.panda.link("panda_hand_tcp").unwrap())
        .translation
        .vector;
    let placements = [study::Placement {
        index: 0,
        at: [tcp.x, tcp.y, tcp.z - 0.05],
        levels: 2,
        stand: 0.0,
        along: 1.0,
        base_depth: 0.0,
    }];
    let chain = Chain {
        name: "c",
        robot: &r,
        kitchen: &f.kitchen,
        segments: vec![
            segment("there", &there, f.goal, false),
            segment("back", &back, f.start, true),
        ],
        start: f.start,
        seed: 3,
        placements: &placements,
    };
    let job = |placement| ChainJob {
        job: Job {
            placement,
            ..chain_job(true).job
        },
        keep_map: true,
    };
    let with = study::run_chain(&chain, &job(Some(0)), study::Logs::None).unwrap();
    let without = study::run_chain(&chain, &job(None), study::Logs::None).unwrap();
    // The first skill runs as in the kitchen alone, sample for sample.
    assert_eq!(with.rollouts[0].samples, without.rollouts[0].samples);
    // The second starts with the stack on the hand: the truth sees it.
    let (a, b) = (
        with.rollouts[1].samples[0].gamma_true,
        without.rollouts[1].samples[0].gamma_true,
    );
    assert!(a < 0.0 && b > 0.0, "{a} {b}");
}

/// A skill of PLACE PLATE's script with the stack standing during it or not.
fn segment<'a>(
    name: &str,
    skill: &'a LinearSystem<7>,
    goal: fields::Vector<7>,
    stacked: bool,
) -> Segment<'a> {
    Segment {
        name: name.into(),
        script: fixture().script.clone(),
        skill,
        goal,
        time_limit: 12.0,
        demo_path: demo(),
        follow: None,
        forget: Vec::new(),
        stacked,
    }
}

/// A skill whose velocity is finite until the arm has moved, then overflows to infinity
/// without an error.
struct Overflowing(LinearSystem<7>, fields::Vector<7>);

impl fields::VectorField<7> for Overflowing {
    fn velocity(&self, x: &fields::Vector<7>) -> Result<fields::Vector<7>, fields::FieldError> {
        if (x - self.1).norm() > 0.05 {
            Ok(fields::Vector::<7>::repeat(f64::MAX))
        } else {
            self.0.velocity(x)
        }
    }
}

#[test]
fn a_skill_that_overflows_stops_its_rollout_with_a_reason_not_the_study() {
    let f = fixture();
    let r = robot(f);
    let stage = Stage::new(&r, &f.kitchen, &f.script, &[]).unwrap();
    let camera = study::camera(&f.panda, 3).unwrap();
    let view = camera.self_view(&f.panda, &stage.hulls).unwrap();
    let skill = Overflowing(skill(f), f.start);
    for method in [Method::Skill, Method::Sdc] {
        let rollout = study::run(
            &r,
            &stage,
            &camera,
            &view,
            &skill,
            &task(f),
            &spec(method, TrackerKind::Ideal),
            &mut |_| {},
        )
        .unwrap();
        let why = rollout.stopped.as_deref().unwrap_or_default();
        assert!(why.contains("finite"), "{why:?}");
        assert!(!rollout.reached);
        assert!(
            rollout
                .samples
                .iter()
                .all(|s| s.q.iter().all(|v| v.is_finite()))
        );
    }
}
