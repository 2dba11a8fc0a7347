//! The demonstrations of a skill script: the path through its waypoints (C¹ in time, at rest
//! at both ends), determinism and variation, the inverse kinematics' residual, the kitchen's
//! state in time, the held object, and scripts that cannot be followed.

use kinematics_panda::{Pose, orientation};
use nalgebra::{Translation3, Vector3};
use scene::{
    HeldSpec, PartRef, PoseSpec, Scene, SceneState, ShapeSpec, SkillScript, Variation, Waypoint,
};

use crate::demos::{Path, States};
use crate::tests::cell;
use crate::{WorkcellError, audit, demonstrate, goal_spread, held_object, script_scene};

fn waypoint(time: f64, position: [f64; 3]) -> Waypoint {
    Waypoint {
        time,
        frame: None,
        position,
        approach: [0.0, 0.0, -1.0],
        x_hint: [1.0, 0.0, 0.0],
        state: SceneState::new(),
        vary: None,
    }
}

/// Three waypoints in free space in front of the robot, gripper down, two demonstrations.
fn script() -> SkillScript {
    SkillScript {
        version: scene::SKILL_FORMAT_VERSION,
        name: "TEST".into(),
        summary: "a test".into(),
        state: SceneState::new(),
        removed: Vec::new(),
        touches: Vec::new(),
        held: None,
        posture: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
        waypoints: vec![
            waypoint(0.0, [0.35, 0.0, 0.6]),
            waypoint(1.5, [0.42, 0.08, 0.55]),
            waypoint(3.0, [0.35, 0.16, 0.6]),
        ],
        variation: Variation {
            seed: 9,
            demos: 2,
            start_m: 0.02,
            start_deg: 3.0,
            waypoint_m: 0.01,
            goal_m: 0.002,
            time_fraction: 0.1,
        },
        rate: 10.0,
        rest_repeats: 5,
    }
}

fn pose(p: [f64; 3], approach: Vector3<f64>) -> Pose {
    Pose::from_parts(
        Translation3::from(Vector3::from(p)),
        orientation(&approach, &Vector3::x()).unwrap(),
    )
}

#[test]
fn the_path_meets_its_waypoints_is_at_rest_at_both_ends_and_c1_between() {
    let times = [0.0, 1.0, 2.5, 3.0];
    let poses = [
        pose([0.4, 0.0, 0.5], Vector3::new(0.0, 0.0, -1.0)),
        pose([0.5, 0.1, 0.45], Vector3::new(0.3, 0.0, -1.0)),
        pose([0.45, 0.2, 0.4], Vector3::new(1.0, 0.0, -0.5)),
        pose([0.4, 0.25, 0.42], Vector3::new(1.0, 0.2, 0.0)),
    ];
    let path = Path::new(&times, &poses).unwrap();
    let at = |t: f64| path.at(t).unwrap();
    for (t, p) in times.iter().zip(&poses) {
        let got = at(*t);
        assert!((got.translation.vector - p.translation.vector).norm() < 1e-12);
        assert!(got.rotation.angle_to(&p.rotation) < 1e-9);
    }
    let velocity = |a: f64, b: f64| {
        let (pa, pb) = (at(a), at(b));
        (
            (pb.translation.vector - pa.translation.vector) / (b - a),
            (pb.rotation * pa.rotation.inverse()).scaled_axis() / (b - a),
        )
    };
    // At rest at both ends: the velocity over a short step is of the order of the step.
    let h = 1e-4;
    for (a, b) in [(0.0, h), (3.0 - h, 3.0)] {
        let (v, w) = velocity(a, b);
        assert!(v.norm() < 1e-3 && w.norm() < 1e-2, "{v} {w}");
    }
    // C¹ at the interior waypoints: the velocity just before equals the one just after, and
    // the path really moves there (steps short enough that the acceleration does not count).
    let h = 1e-6;
    for &t in &times[1..3] {
        let (before, wb) = velocity(t - 2.0 * h, t - h);
        let (after, wa) = velocity(t + h, t + 2.0 * h);
        assert!(before.norm() > 0.01);
        assert!(
            (before - after).norm() < 1e-3 * before.norm().max(1.0),
            "{before} {after}"
        );
        assert!((wb - wa).norm() < 1e-3 * wb.norm().max(1.0), "{wb} {wa}");
    }
    // After the last time, the last pose.
    assert_eq!(at(5.0), poses[3]);
}

#[test]
fn demonstrations_are_seeded_varied_uniform_in_time_and_end_at_rest() {
    let c = cell();
    let s = script();
    let demos = demonstrate(&c.panda, &c.scene, &s).unwrap();
    assert_eq!(demos, demonstrate(&c.panda, &c.scene, &s).unwrap());
    assert_eq!(demos.len(), 2);
    assert_ne!(demos[0].q[0], demos[1].q[0]);
    for d in &demos {
        let dt = d.times[1] - d.times[0];
        assert!(dt > 0.0 && dt <= 0.1 + 1e-12);
        for w in d.times.windows(2) {
            assert!(((w[1] - w[0]) - dt).abs() < 1e-9);
        }
        // The duration is the script's within its time fraction.
        let moving = d.times.len() - 1 - s.rest_repeats;
        let end = d.times[moving];
        assert!((2.7 - 1e-9..=3.3 + 1e-9).contains(&end), "{end}");
        let last = d.q[moving];
        assert!(d.q[moving..].iter().all(|q| *q == last));
        let a = audit(&c.panda, &c.hulls, &c.scene, &s, d).unwrap();
        assert!(a.ik_position < 1e-3 && a.ik_angle < 1e-2, "{a:?}");
        assert!(a.limit_margin >= 0.05 - 1e-9, "{a:?}");
        assert!(a.speed_ratio < 1.0 && a.speed_ratio > 0.0, "{a:?}");
        assert!(a.clearance > 0.02, "{a:?}");
    }
    // Goals vary by at most twice the goal's amplitude.
    let spread = goal_spread(&demos);
    assert!(spread > 0.0 && spread <= 0.004 + 1e-12, "{spread}");
}

#[test]
fn the_kitchen_keeps_pace_with_the_path_and_frames_move_with_it() {
    let c = cell();
    let mut s = script();
    s.waypoints[1].state = SceneState::from([("door".into(), 0.2)]);
    s.waypoints[2].state = SceneState::from([("door".into(), 0.3)]);
    let resolved = crate::demos::resolve(&c.scene, &s).unwrap();
    // The first waypoint takes the first value given, so the door waits there.
    assert_eq!(resolved[0].state["door"], 0.2);
    let times = [0.0, 1.5, 3.0];
    let states = States::new(&resolved, &times);
    assert_eq!(states.at(1.5)["door"], 0.2);
    assert_eq!(states.at(9.0)["door"], 0.3);
    // Two waypoints: the joint and the TCP cover the same fraction of their way at every
    // moment (both at rest at the ends).
    s.waypoints.remove(1);
    s.waypoints[1].time = 2.0;
    s.waypoints[0].state = SceneState::from([("door".into(), 0.0)]);
    let resolved = crate::demos::resolve(&c.scene, &s).unwrap();
    let times = [0.0, 2.0];
    let states = States::new(&resolved, &times);
    let poses: Vec<Pose> = resolved.iter().map(|r| r.pose).collect();
    let path = Path::new(&times, &poses).unwrap();
    let way = (poses[1].translation.vector - poses[0].translation.vector).norm();
    for t in [0.3, 0.7, 1.0, 1.6] {
        let moved = (path.at(t).unwrap().translation.vector - poses[0].translation.vector).norm();
        let door = states.at(t)["door"] / 0.3;
        assert!(
            (moved / way - door).abs() < 1e-9,
            "{t}: {} vs {door}",
            moved / way
        );
        assert!(door > 0.0 && door < 1.0);
    }
    // A waypoint on the door: the handle's point at two door angles, turned about the hinge.
    let mut w = waypoint(0.0, [-0.05, 0.0, 0.64]);
    w.frame = Some("door".into());
    w.approach = [1.0, 0.0, 0.0];
    w.x_hint = [0.0, 1.0, 0.0];
    let mut s = script();
    s.waypoints = vec![w.clone(), w];
    s.waypoints[1].time = 1.0;
    s.waypoints[1].state = SceneState::from([("door".into(), 0.4)]);
    let r = crate::demos::resolve(&c.scene, &s).unwrap();
    let door = c
        .scene
        .bodies()
        .iter()
        .position(|b| b.name == "door")
        .unwrap();
    for (k, angle) in [(0, 0.0), (1, 0.4)] {
        let frame = c
            .scene
            .body_poses(&SceneState::from([("door".into(), angle)]))
            .unwrap()[door];
        let expect = frame * nalgebra::Point3::new(-0.05, 0.0, 0.64);
        assert!((r[k].pose.translation.vector - expect.coords).norm() < 1e-12);
    }
    assert!((r[0].pose.translation.vector - r[1].pose.translation.vector).norm() > 0.1);
}

#[test]
fn a_held_object_is_part_of_the_robot_and_a_removed_part_leaves_the_kitchen() {
    let c = cell();
    let mut s = script();
    s.held = Some(HeldSpec {
        name: "plate".into(),
        shape: ShapeSpec::Cylinder {
            radius: 0.11,
            half_height: 0.005,
        },
        tcp_from_object: PoseSpec {
            xyz: [0.0, 0.0, 0.10],
            rpy: [-std::f64::consts::FRAC_PI_2, 0.0, 0.0],
        },
    });
    let held = held_object(&c.panda, &s).unwrap().unwrap();
    let mut hulls = c.hulls.clone();
    hulls.hold(held).unwrap();
    let q = c.panda.config(&s.posture).unwrap();
    let poses = c.panda.forward_kinematics(&q);
    let tcp = *poses.get(c.panda.link("panda_hand_tcp").unwrap());
    // The plate's centre 10 cm along the approach, its rim 10.5 cm across along the TCP's y
    // (its axis) is not in it, 10.5 cm along the TCP's x is.
    let robot = hulls.posed(&poses);
    let along = |v: Vector3<f64>| nalgebra::Point3::from(tcp * nalgebra::Point3::from(v));
    assert!(robot.contains(&along(Vector3::new(0.0, 0.0, 0.10))));
    assert!(robot.contains(&along(Vector3::new(0.105, 0.0, 0.10))));
    assert!(!robot.contains(&along(Vector3::new(0.0, 0.02, 0.10))));
    assert!(
        !c.hulls
            .posed(&poses)
            .contains(&along(Vector3::new(0.105, 0.0, 0.10)))
    );
    // Taking a part out.
    s.removed = vec![PartRef {
        body: "cups".into(),
        part: "cup-0".into(),
    }];
    let fewer = script_scene(&c.scene, &s).unwrap();
    let count = |sc: &Scene| sc.bodies().iter().map(|b| b.parts.len()).sum::<usize>();
    assert_eq!(count(&fewer) + 1, count(&c.scene));
    s.removed[0].part = "cup-9".into();
    assert!(matches!(
        script_scene(&c.scene, &s),
        Err(WorkcellError::UnknownPart(_))
    ));
}

#[test]
fn scripts_that_cannot_be_followed_say_where() {
    let c = cell();
    let fails = |edit: &dyn Fn(&mut SkillScript), at: &str| {
        let mut s = script();
        edit(&mut s);
        match demonstrate(&c.panda, &c.scene, &s) {
            Err(WorkcellError::Script { at: got, .. }) => assert!(got.contains(at), "{got}"),
            other => panic!("{at}: {other:?}"),
        }
    };
    fails(&|s| s.rate = 0.0, "rate");
    fails(&|s| s.rate = f64::NAN, "rate");
    fails(&|s| s.variation.demos = 0, "variation");
    fails(&|s| s.variation.start_m = -1.0, "variation");
    fails(&|s| s.waypoints.truncate(1), "waypoints");
    fails(&|s| s.waypoints[0].time = 0.5, "waypoints");
    fails(&|s| s.waypoints[2].time = 1.0, "waypoints[2]");
    fails(
        &|s| s.waypoints[1].position[0] = f64::INFINITY,
        "waypoints[1]",
    );
    fails(
        &|s| s.waypoints[1].frame = Some("oven".into()),
        "waypoints[1]",
    );
    fails(&|s| s.waypoints[1].x_hint = [0.0, 0.0, 2.0], "waypoints[1]");
    fails(&|s| s.waypoints[1].vary = Some(-0.1), "waypoints[1]");
    // Out of reach: the demonstration and the moment are named.
    fails(
        &|s| s.waypoints[2].position = [2.0, 0.0, 0.5],
        "demonstration 0",
    );
    // A door beyond its limit is the scene's error.
    let mut s = script();
    s.waypoints[1].state = SceneState::from([("door".into(), 3.0)]);
    assert!(matches!(
        demonstrate(&c.panda, &c.scene, &s),
        Err(WorkcellError::Scene(_))
    ));
}
