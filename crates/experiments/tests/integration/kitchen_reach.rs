//! The kitchen's key poses against the Panda's reach (issue 22): inverse kinematics from the
//! ready pose and other starts to each, within the limits with a 0.1 rad margin, checked
//! through the forward kinematics, and clear of the kitchen by the exact robot-scene distance.
//! Holding the handle, the door opens clear of the kitchen only to about 25°, so OPEN DOOR
//! lets go there and pushes the door on to 75° (decision 0019).

use kinematics_panda::{
    IkConfig, LinkId, Panda, Piece, Pose, RobotHulls, RobotMeshes, orientation,
};
use nalgebra::{Translation3, Vector3};
use rand::{Rng, SeedableRng};
use scene::kitchen::KeyPose;

/// Starts for the inverse kinematics towards `position`: the ready pose, the ready pose turned
/// towards it about the base, that with the elbow and the wrist opened (a low target,
/// approached upwards), then 48 seeded random starts within the limits.
fn starts(panda: &Panda, config: &IkConfig, position: &Vector3<f64>) -> Vec<Q> {
    let ready = Q::from_column_slice(&config.rest);
    let mut turned = ready;
    turned[0] = position.y.atan2(position.x);
    let mut opened = turned;
    (opened[1], opened[3], opened[5]) = (0.5, -1.2, 0.4);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
    let random = (0..48).map(|_| {
        Q::from_fn(|i, _| {
            let [lo, hi] = panda.limits()[i];
            rng.random_range(lo + 0.2..hi - 0.2)
        })
    });
    [ready, turned, opened].into_iter().chain(random).collect()
}

type Q = nalgebra::SVector<f64, 7>;

/// The kitchen at a key pose's state, with the exact robot-scene distance, and the index of
/// the part the hand touches there.
struct AtKey {
    truth: workcell::SceneTruth,
    touched: Option<usize>,
}

fn at_key(scene: &scene::Scene, base: LinkId, key: &KeyPose) -> AtKey {
    let posed = scene.posed(&key.state).unwrap();
    let truth = workcell::SceneTruth::new(scene, &posed, &[base]).unwrap();
    let touched = key
        .touches
        .map(|(body, part)| truth.find(body, part).unwrap());
    AtKey { truth, touched }
}

/// The best clearance (m) by the ground truth, the touched part aside, over the inverse
/// kinematics solutions from `starts` that reach `target` within the limits with a 0.1 rad
/// margin (each checked through the forward kinematics: 1 mm, 0.5°); `None` when no start
/// reaches it.
fn best_clearance(
    panda: &Panda,
    hulls: &RobotHulls,
    at: &AtKey,
    target: &Pose,
    starts: &[Q],
) -> Option<f64> {
    let tcp = panda.link("panda_hand_tcp").unwrap();
    let base = panda.link("panda_link0").unwrap();
    let config = IkConfig {
        limit_margin: 0.1,
        ..IkConfig::default()
    };
    starts
        .iter()
        .filter_map(|q0| {
            let s = panda.inverse_kinematics(tcp, target, q0, &config).ok()?;
            let got = *panda.forward_kinematics(&s.q).get(tcp);
            let dp = (got.translation.vector - target.translation.vector).norm();
            let dz = (got.rotation * Vector3::z()).angle(&(target.rotation * Vector3::z()));
            assert!(dp < 1e-3 && dz < 0.5f64.to_radians(), "{dp} m, {dz} rad");
            let margin = (0..7)
                .map(|i| {
                    let [lo, hi] = panda.limits()[i];
                    (s.q[i] - lo).min(hi - s.q[i])
                })
                .fold(f64::INFINITY, f64::min);
            assert!(margin >= 0.1 - 1e-9, "margin {margin}");
            let robot = hulls.posed(&panda.forward_kinematics(&s.q));
            let skip = |p: Piece, k: usize| Some(k) == at.touched || p == Piece::Link(base);
            Some(robot.clearance(at.truth.obstacles(), skip).unwrap())
        })
        .max_by(|a, b| a.distance.total_cmp(&b.distance))
        .map(|c| {
            let (body, part) = at.truth.name(c.obstacle);
            println!("  nearest: {:?} and {body}/{part}", c.piece);
            c.distance
        })
}

fn target_of(key: &KeyPose) -> Pose {
    Pose::from_parts(
        Translation3::from(key.position),
        orientation(&key.approach, &key.x_hint).unwrap(),
    )
}

#[test]
fn the_key_poses_are_reachable_with_margin_and_clear_of_the_kitchen() {
    let panda = Panda::new();
    let hulls = RobotHulls::new(&RobotMeshes::new(&panda).unwrap()).unwrap();
    let base = panda.link("panda_link0").unwrap();
    let scene = scene::Scene::from_spec(scene::kitchen::kitchen()).unwrap();
    let config = IkConfig::default();
    let keys = scene::kitchen::key_poses();
    assert_eq!(keys.len(), 7);
    for key in &keys {
        let at = at_key(&scene, base, key);
        let best = best_clearance(
            &panda,
            &hulls,
            &at,
            &target_of(key),
            &starts(&panda, &config, &key.position),
        );
        println!("{}: best clearance {best:?} m", key.name);
        // Measured (decision 0019): at least 1.3 cm between the robot and every part but
        // the one the hand touches.
        let best = best.unwrap_or_else(|| panic!("{}: unreachable", key.name));
        assert!(best > 0.01, "{}: {best} m", key.name);
    }
}

/// The best ground-truth clearance (m) of the robot, the touched part aside, over inverse
/// kinematics solutions of key pose `k` turned with the door to `degrees` (as a hand that keeps
/// its grip, or its push, would be), from 60 seeded starts; `None` when no start reaches it.
fn turned_with_the_door(k: usize, degrees: f64) -> Option<f64> {
    let panda = Panda::new();
    let hulls = RobotHulls::new(&RobotMeshes::new(&panda).unwrap()).unwrap();
    let base = panda.link("panda_link0").unwrap();
    let scene = scene::Scene::from_spec(scene::kitchen::kitchen()).unwrap();
    let door = scene
        .bodies()
        .iter()
        .position(|b| b.name == "door")
        .unwrap();
    let key = scene::kitchen::key_poses().swap_remove(k);
    let state = scene::SceneState::from([("door".to_string(), degrees.to_radians())]);
    let turned = scene.body_poses(&state).unwrap()[door]
        * scene.body_poses(&key.state).unwrap()[door].inverse();
    let at = at_key(
        &scene,
        base,
        &KeyPose {
            state,
            ..key.clone()
        },
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
    let starts: Vec<Q> = (0..60)
        .map(|_| {
            Q::from_fn(|i, _| {
                let [lo, hi] = panda.limits()[i];
                rng.random_range(lo + 0.2..hi - 0.2)
            })
        })
        .collect();
    best_clearance(&panda, &hulls, &at, &(turned * target_of(&key)), &starts)
}

#[test]
fn holding_the_handle_the_door_opens_clear_of_the_kitchen_only_to_about_25_degrees() {
    // Measured (decision 0019): the closed-door grasp, turned with the door about its hinge,
    // has a configuration with more than 1 cm of clearance (by the exact robot-scene
    // distance) up to 25°; from 35° every configuration found meets the door or the floor.
    for degrees in [0.0, 10.0, 20.0, 25.0] {
        let best = turned_with_the_door(0, degrees).unwrap();
        assert!(best > 0.01, "at {degrees}°: {best} m");
    }
    for degrees in [35.0, 45.0, 60.0, 75.0] {
        assert!(
            turned_with_the_door(0, degrees).is_none_or(|best| best < 0.0),
            "at {degrees}°"
        );
    }
}

#[test]
fn pushing_its_inner_face_the_door_opens_clear_of_the_kitchen_from_25_to_75_degrees() {
    // The push pose (key pose 2, at 75°) turned back with the door: a hand that keeps pushing
    // there has a configuration clear of the kitchen, the door's panel aside, all the way.
    for degrees in [25.0, 35.0, 45.0, 55.0, 65.0, 75.0] {
        let best = turned_with_the_door(2, degrees);
        println!("push at {degrees}°: best clearance {best:?} m");
        let best = best.unwrap_or_else(|| panic!("at {degrees}°: unreachable"));
        assert!(best > 0.01, "at {degrees}°: {best} m");
    }
}
