//! The kitchen's key poses against the Panda's reach (issue 22): inverse kinematics from the
//! ready pose and other starts to each, within the limits with a 0.1 rad margin, checked
//! through the forward kinematics. Five of the six are reached; the handle of the door open
//! at 75° is not (decision 0019).

use kinematics_panda::{IkConfig, Panda, Pose, orientation};
use nalgebra::{Translation3, Vector3};
use rand::{Rng, SeedableRng};

#[test]
fn five_of_the_six_key_poses_are_reachable_with_margin() {
    let panda = Panda::new();
    let tcp = panda.link("panda_hand_tcp").unwrap();
    let config = IkConfig {
        limit_margin: 0.1,
        ..IkConfig::default()
    };
    let ready = nalgebra::SVector::<f64, 7>::from_column_slice(&config.rest);
    let mut report = Vec::new();
    for key in scene::kitchen::key_poses() {
        let rotation = orientation(&key.approach, &key.x_hint).unwrap();
        let target = Pose::from_parts(Translation3::from(key.position), rotation);
        // From the ready pose, then from it turned towards the target about the base, then
        // from that with the elbow and the wrist opened (a low target, approached upwards).
        let mut turned = ready;
        turned[0] = key.position.y.atan2(key.position.x);
        let mut opened = turned;
        (opened[1], opened[3], opened[5]) = (0.5, -1.2, 0.4);
        // Then seeded random starts within the limits.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
        let random = (0..48).map(|_| {
            nalgebra::SVector::<f64, 7>::from_fn(|i, _| {
                let [lo, hi] = panda.limits()[i];
                rng.random_range(lo + 0.2..hi - 0.2)
            })
        });
        let starts: Vec<_> = [ready, turned, opened].into_iter().chain(random).collect();
        let solved = starts
            .iter()
            .map(|q0| panda.inverse_kinematics(tcp, &target, q0, &config))
            .min_by(|a, b| match (a, b) {
                (Ok(_), _) => std::cmp::Ordering::Less,
                (_, Ok(_)) => std::cmp::Ordering::Greater,
                _ => std::cmp::Ordering::Equal,
            })
            .expect("three starts");
        match solved {
            Ok(s) => {
                let got = *panda.forward_kinematics(&s.q).get(tcp);
                let dp = (got.translation.vector - key.position).norm();
                let dz = (got.rotation * Vector3::z()).angle(&key.approach.normalize());
                assert!(
                    dp < 1e-3 && dz < 0.5f64.to_radians(),
                    "{}: {dp} m, {dz} rad",
                    key.name
                );
                let margin = (0..7)
                    .map(|i| {
                        let [lo, hi] = panda.limits()[i];
                        (s.q[i] - lo).min(hi - s.q[i])
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!(margin >= 0.1 - 1e-9, "{}: margin {margin}", key.name);
            }
            Err(e) => report.push(format!("{}: {e}", key.name)),
        }
    }
    // Measured (decision 0019): with the door open at 75° its handle faces the floor, and no
    // start of 51 finds a configuration that holds it from below within the limits. The
    // other five are reached; the layout is still to be changed for the sixth.
    assert_eq!(report.len(), 1, "unreachable:\n{}", report.join("\n"));
    assert!(report[0].starts_with("handle, door open"), "{}", report[0]);
}

/// The best ground-truth clearance (m) of the robot, the handle aside, over inverse-kinematics
/// solutions of the closed-door grasp turned with the door to `degrees`, from 60 seeded
/// starts; `None` when no start finds one.
fn grasp_turned_with_the_door(degrees: f64) -> Option<f64> {
    use kinematics_panda::{Piece, RobotHulls, RobotMeshes};
    let panda = Panda::new();
    let hulls = RobotHulls::new(&RobotMeshes::new(&panda).unwrap()).unwrap();
    let tcp = panda.link("panda_hand_tcp").unwrap();
    let base = panda.link("panda_link0").unwrap();
    let config = IkConfig {
        limit_margin: 0.1,
        ..IkConfig::default()
    };
    let scene = scene::Scene::from_spec(scene::kitchen::kitchen()).unwrap();
    let door = scene
        .bodies()
        .iter()
        .position(|b| b.name == "door")
        .unwrap();
    let closed = scene::kitchen::key_poses().into_iter().next().unwrap();
    let state = scene::SceneState::from([("door".to_string(), degrees.to_radians())]);
    let turned = scene.body_poses(&state).unwrap()[door]
        * scene.body_poses(&closed.state).unwrap()[door].inverse();
    let grasp = Pose::from_parts(
        Translation3::from(closed.position),
        orientation(&closed.approach, &closed.x_hint).unwrap(),
    );
    let target = turned * grasp;
    let posed = scene.posed(&state).unwrap();
    let truth = workcell::SceneTruth::new(&scene, &posed, &[base]).unwrap();
    let handle = truth.find("door", "handle").unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
    (0..60)
        .filter_map(|_| {
            let q0 = nalgebra::SVector::<f64, 7>::from_fn(|i, _| {
                let [lo, hi] = panda.limits()[i];
                rng.random_range(lo + 0.2..hi - 0.2)
            });
            let s = panda.inverse_kinematics(tcp, &target, &q0, &config).ok()?;
            let robot = hulls.posed(&panda.forward_kinematics(&s.q));
            let skip = |p: Piece, k: usize| k == handle || p == Piece::Link(base);
            Some(robot.clearance(truth.obstacles(), skip).unwrap().distance)
        })
        .reduce(f64::max)
}

#[test]
fn holding_the_handle_the_door_opens_clear_of_the_kitchen_only_to_about_25_degrees() {
    // Measured (decision 0019): the closed-door grasp, turned with the door about its hinge,
    // has a configuration with more than 1 cm of clearance (by the exact robot-scene
    // distance) up to 25°; from 35° every configuration found meets the door or the floor.
    for degrees in [0.0, 10.0, 20.0, 25.0] {
        let best = grasp_turned_with_the_door(degrees).unwrap();
        assert!(best > 0.01, "at {degrees}°: {best} m");
    }
    for degrees in [35.0, 45.0, 60.0, 75.0] {
        assert!(
            grasp_turned_with_the_door(degrees).is_none_or(|best| best < 0.0),
            "at {degrees}°"
        );
    }
}
