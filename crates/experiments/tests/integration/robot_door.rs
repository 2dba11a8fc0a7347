//! OPEN DOOR's door following the hand (decision 0023): the follower's angle against the
//! scene's own poses of the door, its let-go and slip rules, a rollout that opens the door
//! with a linear skill along the first demonstration's ends, and the map forgetting a body
//! that moved.

use std::sync::OnceLock;

use experiments::robot_study::{
    self as study, Follow, Follower, GRIP_SLIP, LET_GO_TOLERANCE, Method, Stage, Task, TrackerKind,
};
use fields::{LinearSystem, Matrix, Vector};
use nalgebra::{Point3, Vector3};
use proptest::prelude::*;
use scene::{CloudMap, SceneState, SkillScript, VOXEL};

use super::robot_study::{fixture, robot, spec};

/// OPEN DOOR's script, its first demonstration's start, the configuration where the door
/// reaches the let-go angle, and that angle.
struct Door {
    script: SkillScript,
    start: Vector<7>,
    at_let_go: Vector<7>,
    let_go: f64,
}

fn door() -> &'static Door {
    static D: OnceLock<Door> = OnceLock::new();
    D.get_or_init(|| {
        let f = fixture();
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(experiments::dishwasher::SKILLS_DIR);
        let skills = experiments::dishwasher::demonstrate_named(
            &dir,
            "open-door",
            &f.panda,
            &f.hulls,
            &f.kitchen,
        )
        .unwrap();
        let s = &skills[0];
        let demo = &s.demos[0];
        let let_go = demo.states.last().unwrap()["door"];
        let k = demo
            .states
            .iter()
            .position(|st| st["door"] >= let_go)
            .unwrap();
        Door {
            script: s.script.clone(),
            start: demo.q[0],
            at_let_go: demo.q[k],
            let_go,
        }
    })
}

fn tcp_at(q: &Vector<7>) -> Point3<f64> {
    let f = fixture();
    let tcp = f.panda.link("panda_hand_tcp").unwrap();
    Point3::from(f.panda.forward_kinematics(q).get(tcp).translation.vector)
}

fn follower() -> Follower {
    let d = door();
    Follower::new(
        &fixture().kitchen,
        &SceneState::new(),
        &Follow {
            body: "door".into(),
            let_go: d.let_go,
        },
        &tcp_at(&d.start),
    )
    .unwrap()
}

/// The door's axis (world frame): the hinge turns about −y.
const AXIS: Vector3<f64> = Vector3::new(0.0, -1.0, 0.0);

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// A TCP on the grasp point's circle, moved along the hinge axis, gives back the angle;
    /// the grasp point there is the scene's own pose of the door applied to the grasp.
    #[test]
    fn the_door_takes_the_angle_of_the_hand_on_its_circle(
        fraction in 0.0f64..0.99,
        along in -0.015f64..0.015,
    ) {
        let d = door();
        let kitchen = &fixture().kitchen;
        let mut f = follower();
        let angle = fraction * d.let_go;
        let poses = |a: f64| {
            kitchen
                .body_poses(&SceneState::from([("door".to_string(), a)]))
                .unwrap()[f.body()]
        };
        let grasp_body = poses(0.0).inverse_transform_point(&tcp_at(&d.start));
        let expected = poses(angle) * grasp_body;
        prop_assert!((f.grasp_at(angle) - expected).norm() < 1e-12);
        let tcp = expected + AXIS * along;
        prop_assert!((f.angle_towards(&tcp) - angle).abs() < 1e-12);
        f.follow(&tcp);
        let s = f.state();
        prop_assert!((s.angle - angle).abs() < 1e-12 && !s.released && !s.slipped);
        prop_assert!((s.grip_error - along.abs()).abs() < 1e-12);
    }
}

#[test]
fn the_hand_lets_go_at_the_let_go_angle_and_a_slip_leaves_the_door() {
    let d = door();
    // Beyond the let-go angle: the door stops there and no longer follows.
    let mut f = follower();
    assert!(f.follow(&f.grasp_at(d.let_go + 0.02)));
    let s = f.state();
    assert!(s.released && s.angle == d.let_go);
    assert!(
        (s.grip_error - (f.grasp_at(d.let_go + 0.02) - f.grasp_at(d.let_go)).norm()).abs() < 1e-12
    );
    assert!(!f.follow(&f.grasp_at(0.1)));
    assert_eq!(f.state().angle, d.let_go);
    // Just short of it, within the tolerance: let go.
    let mut f = follower();
    f.follow(&f.grasp_at(d.let_go - 0.5 * LET_GO_TOLERANCE));
    assert!(f.state().released && f.state().angle == d.let_go);
    // A hand 1 mm beyond the slip distance from the grasp point: the door stays.
    let mut f = follower();
    f.follow(&f.grasp_at(0.1));
    let off = f.grasp_at(0.15) + AXIS * (GRIP_SLIP + 1e-3);
    assert!(!f.follow(&off));
    let s = f.state();
    assert!(s.slipped && !s.released && (s.angle - 0.1).abs() < 1e-12);
    assert!(!f.follow(&f.grasp_at(0.2)));
    // A non-finite hand slips, never a NaN angle.
    let mut f = follower();
    f.follow(&Point3::new(f64::NAN, 0.0, 0.0));
    assert!(f.state().slipped && f.state().angle == 0.0);
}

#[test]
fn a_body_that_is_not_a_hinge_or_a_let_go_outside_its_range_is_refused() {
    let fx = fixture();
    let tcp = tcp_at(&door().start);
    let make = |body: &str, let_go: f64, state: SceneState| {
        Follower::new(
            &fx.kitchen,
            &state,
            &Follow {
                body: body.into(),
                let_go,
            },
            &tcp,
        )
    };
    let closed = SceneState::new();
    assert!(make("counter", 0.1, closed.clone()).is_err());
    assert!(make("lower-rack", 0.1, closed.clone()).is_err());
    assert!(make("no-such-body", 0.1, closed.clone()).is_err());
    assert!(make("door", 2.0, closed.clone()).is_err());
    let half_open = SceneState::from([("door".to_string(), 0.5)]);
    assert!(make("door", 0.3, half_open).is_err());
    assert!(make("door", 0.3, closed).is_ok());
    let r = robot(fx);
    let stage = Stage::new(&r, &fx.kitchen, &door().script, &[]).unwrap();
    let counter = Follow {
        body: "counter".into(),
        let_go: 0.1,
    };
    assert!(stage.with_follow(counter).is_err());
}

/// The rollout of the linear skill from the demonstration's start to where it lets go, on
/// the ideal tracker, with the door following or not.
fn open_rollout(goal: Vector<7>, follow: bool) -> study::Rollout {
    logged_rollout(goal, follow, &mut |_| {}).1
}

/// [`open_rollout`] with its stage, every cycle seen by `observe`.
fn logged_rollout(
    goal: Vector<7>,
    follow: bool,
    observe: &mut dyn FnMut(&study::CycleView<'_>),
) -> (Stage, study::Rollout) {
    let fx = fixture();
    let d = door();
    let r = robot(fx);
    let mut stage = Stage::new(&r, &fx.kitchen, &d.script, &[]).unwrap();
    if follow {
        stage = stage
            .with_follow(Follow {
                body: "door".into(),
                let_go: d.let_go,
            })
            .unwrap();
    }
    let camera = study::camera(&fx.panda, 4).unwrap();
    let view = camera.self_view(&fx.panda, &stage.hulls).unwrap();
    let skill = LinearSystem::new(-1.0 * Matrix::<7>::identity(), goal).unwrap();
    let task = Task {
        start: d.start,
        goal,
        time_limit: 8.0,
        seed: 4,
        pushes: Vec::new(),
    };
    let rollout = study::run(
        &r,
        &stage,
        &camera,
        &view,
        &skill,
        &task,
        &spec(Method::Skill, TrackerKind::Ideal),
        observe,
    )
    .unwrap();
    (stage, rollout)
}

#[test]
fn the_log_shows_the_door_where_the_hand_turned_it() {
    let fx = fixture();
    let mut logger = study::RolloutLogger::new(&fx.panda, &fx.rdf);
    let (stage, rollout) = logged_rollout(door().at_let_go, true, &mut |v| logger.observe(v));
    let log = logger
        .finish(
            &stage,
            &fx.meshes,
            &rollout,
            std::collections::BTreeMap::new(),
            &[],
            None,
        )
        .unwrap();
    let doors: Vec<_> = log
        .frames
        .iter()
        .filter_map(|f| f.entities.iter().find(|e| e.id == "scene/door"))
        .collect();
    assert_eq!(doors.len(), rollout.cycles.len());
    // The first cycle's door is the closed one of time 0; the last has turned.
    let closed = log.entities.iter().find(|e| e.id == "scene/door").unwrap();
    assert_eq!(doors[0].primitives, closed.primitives);
    assert_ne!(doors.last().unwrap().primitives, closed.primitives);
    let angles: Vec<f64> = rollout
        .cycles
        .iter()
        .map(|c| c.follow_angle.unwrap())
        .collect();
    assert!(angles.windows(2).all(|w| w[1] >= w[0] - 1e-9) && angles[0] == 0.0);
    formats::scan_log::encode_scan(&log).unwrap();
}

#[test]
fn open_door_turns_the_door_and_the_truth_sees_it_where_the_hand_left_it() {
    let fx = fixture();
    let d = door();
    let rollout = open_rollout(d.at_let_go, true);
    let s = rollout.followed.expect("the door followed");
    assert!(s.released && !s.slipped && s.angle == d.let_go, "{s:?}");
    assert!(s.grip_error < GRIP_SLIP, "{s:?}");
    assert!(rollout.reached);
    // The last sample's truth against a stage built with the door where the hand left it.
    let r = robot(fx);
    let mut open = d.script.clone();
    open.state.insert("door".into(), d.let_go);
    let opened = Stage::new(&r, &fx.kitchen, &open, &[]).unwrap();
    let last = rollout.samples.last().unwrap();
    let expected = opened.clearance(&fx.panda, &Vector::<7>::from(last.q));
    assert!(
        (last.gamma_true - expected).abs() < 1e-12,
        "{} {expected}",
        last.gamma_true
    );
    // Without the follower the same motion reaches the pose, but the door stays shut: the
    // truth at the end is the closed kitchen's.
    let still = open_rollout(d.at_let_go, false);
    assert!(still.followed.is_none() && still.reached);
    let closed = Stage::new(&r, &fx.kitchen, &d.script, &[]).unwrap();
    let end = still.samples.last().unwrap();
    let shut = closed.clearance(&fx.panda, &Vector::<7>::from(end.q));
    assert!((end.gamma_true - shut).abs() < 1e-12);
    assert!((shut - expected).abs() > 1e-4, "{shut} {expected}");
}

#[test]
fn a_hand_that_leaves_the_handle_slips_and_does_not_reach_its_task() {
    let d = door();
    // Towards the start pulled back 0.6 rad on the shoulder: the hand leaves the circle.
    let mut away = d.start;
    away[1] -= 0.6;
    let rollout = open_rollout(away, true);
    let s = rollout.followed.expect("the door followed");
    assert!(s.slipped && !s.released && s.angle < d.let_go, "{s:?}");
    assert!(!rollout.reached);
}

#[test]
fn the_map_forgets_a_moved_body_where_it_was_but_not_where_it_is() {
    let fx = fixture();
    let kitchen = &fx.kitchen;
    let state = |a: f64| SceneState::from([("door".to_string(), a)]);
    let (closed, open) = (
        kitchen.posed(&state(0.0)).unwrap(),
        kitchen.posed(&state(1.3)).unwrap(),
    );
    let mut map = CloudMap::new(VOXEL).unwrap();
    map.merge(closed.surface_samples(0.02, 1), |_| true);
    map.merge(open.surface_samples(0.02, 2), |_| true);
    let door = kitchen
        .bodies()
        .iter()
        .position(|b| b.name == "door")
        .unwrap();
    let points = map.points();
    let near =
        |posed: &scene::PosedScene, p: &Point3<f64>| posed.body_distance(door, &p.coords).0 < VOXEL;
    // Brute force: the points near the closed door and not near the open one.
    let ghosts = points
        .iter()
        .filter(|p| near(&closed, p) && !near(&open, p))
        .count();
    assert!(ghosts > 100, "{ghosts}");
    let forgot = study::forget_moved(
        &mut map,
        &["door".to_string()],
        &[(kitchen.clone(), closed.clone())],
        (kitchen, &open),
    );
    assert_eq!(forgot, ghosts);
    assert_eq!(map.len(), points.len() - ghosts);
    assert!(
        map.points()
            .iter()
            .all(|p| !near(&closed, p) || near(&open, p))
    );
    // A body no kitchen has: nothing forgotten.
    let none = study::forget_moved(
        &mut map,
        &["no-such-body".to_string()],
        &[(kitchen.clone(), closed)],
        (kitchen, &open),
    );
    assert_eq!(none, 0);
}

#[test]
fn a_kept_map_forgets_the_body_the_hand_turns_when_the_skill_starts() {
    let fx = fixture();
    let d = door();
    let r = robot(fx);
    let follow = Follow {
        body: "door".into(),
        let_go: d.let_go,
    };
    let camera = study::camera(&fx.panda, 4).unwrap();
    let skill = LinearSystem::new(-1.0 * Matrix::<7>::identity(), d.at_let_go).unwrap();
    // One cycle: its frame is taken with the door where it starts.
    let task = Task {
        start: d.start,
        goal: d.at_let_go,
        time_limit: study::PERIOD,
        seed: 4,
        pushes: Vec::new(),
    };
    let plain = Stage::new(&r, &fx.kitchen, &d.script, &[]).unwrap();
    let door_index = plain
        .scene
        .bodies()
        .iter()
        .position(|b| b.name == "door")
        .unwrap();
    let on_door = |p: &Point3<f64>| {
        plain.posed.body_distance(door_index, &p.coords).0 <= study::FILTER_MARGIN
    };
    // What an earlier skill saw: the whole kitchen with the door closed.
    let seen = || {
        let mut map = CloudMap::new(VOXEL).unwrap();
        map.merge(plain.posed.surface_samples(0.02, 1), |_| true);
        map
    };
    let before = seen().points();
    let door_points = before.iter().filter(|p| on_door(p)).count();
    assert!(door_points > 100, "{door_points}");
    let after = |follows: bool| {
        let mut stage = Stage::new(&r, &fx.kitchen, &d.script, &[]).unwrap();
        if follows {
            stage = stage.with_follow(follow.clone()).unwrap();
        }
        let view = camera.self_view(&fx.panda, &stage.hulls).unwrap();
        let mut map = seen();
        let rollout = study::run_on(
            &r,
            &stage,
            &camera,
            &view,
            &skill,
            &task,
            &spec(Method::Skill, TrackerKind::Ideal),
            &mut map,
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(rollout.cycles.len(), 1);
        map.points()
    };
    // Turning it, the map keeps none of the door; the rest of what was seen stays.
    let turned = after(true);
    assert_eq!(turned.iter().filter(|p| on_door(p)).count(), 0);
    let rest = |points: &[Point3<f64>]| points.iter().filter(|p| !on_door(p)).count();
    assert!(
        rest(&turned) >= rest(&before),
        "{} vs {}",
        rest(&turned),
        rest(&before)
    );
    // Not turning it, the door stays in the map as an obstacle.
    let kept = after(false).iter().filter(|p| on_door(p)).count();
    assert!(kept > door_points / 2, "{kept} of {door_points}");
}
