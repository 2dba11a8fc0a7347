//! The robot study's loop over the fields other than the robot field's every point: the
//! configuration-space distance field (stored sets, held and bare, and the lever term) and
//! the baselines in joint space, each checked against an independent evaluation of the field
//! at the start.

use experiments::robot_study::{
    self as study, Method, Robot, RolloutSpec, Stage, Task, TrackerKind,
};
use fields::{LinearSystem, Matrix};
use kinematics_panda::RobotHulls;
use scene::{Scene, kitchen};

use crate::robot_study::{Fixture, fixture, robot, skill, spec, task};

/// A small CDF over the region PLACE PLATE moves through: 0.1 m nodes, 4 starts each.
fn small_cdf(f: &Fixture, hulls: &RobotHulls) -> cdf::Cdf {
    let config = cdf::CdfConfig {
        r: [0.2, 1.0],
        z: [-0.2, 0.9],
        spacing: 0.1,
        starts: 4,
        ..cdf::CdfConfig::default()
    };
    let data = cdf::CdfData::generate(&f.panda, hulls, &config, |_, _| {}).unwrap();
    cdf::Cdf::new(data).unwrap()
}

#[test]
fn over_the_cdf_the_loop_sees_the_field_of_the_robot_it_bends() {
    use fields::ConfigDistanceField;
    let f = fixture();
    let r = robot(f);
    let mut stage = Stage::new(&r, &f.kitchen, &f.script, &[]).unwrap();
    stage.exact_spacing = 0.05;
    let bare = small_cdf(f, &f.hulls);
    let held = cdf::Cdf::new(
        bare.data()
            .holding(&f.panda, &stage.hulls, |_, _| {})
            .unwrap(),
    )
    .unwrap();
    let camera = study::camera(&f.panda, 3).unwrap();
    let view = camera.self_view(&f.panda, &stage.hulls).unwrap();
    let short = Task {
        time_limit: 0.4,
        ..task(f)
    };
    let spec = RolloutSpec {
        exact_cloud: true,
        nearest_first: true,
        field: study::RobotField::Cdf,
        ..spec(Method::Sdc, TrackerKind::Ideal)
    };
    // Without the robot's CDF, the rollout is refused.
    let refused = study::run(
        &r,
        &stage,
        &camera,
        &view,
        &skill(f),
        &short,
        &spec,
        &mut |_| {},
    );
    assert!(format!("{:#}", refused.unwrap_err()).contains("CDF"));
    // So is one over the lever term without it.
    let refused = study::run(
        &r,
        &stage,
        &camera,
        &view,
        &skill(f),
        &short,
        &RolloutSpec {
            field: study::RobotField::CdfNetLever,
            ..spec
        },
        &mut |_| {},
    );
    assert!(format!("{:#}", refused.unwrap_err()).contains("lever term"));
    let plate = study::held_field(&f.panda, &f.script).unwrap().unwrap();
    let lever = cdf::HeldByLever {
        bare: &bare as &dyn cdf::PointConfigField,
        panda: &f.panda,
        object: &plate,
        lever: 1.2,
    };
    let with_cdf = Robot {
        cdf: Some(study::RobotCdf {
            bare: &bare,
            held: &held,
        }),
        cdf_lever: Some(&lever),
        ..robot(f)
    };
    let tcp = f.panda.link("panda_hand_tcp").unwrap();
    // A skill so slow that the arm stays at the start over the first period: the cycle's Γ
    // (the least over its steps) is the field at the start.
    let slow = LinearSystem::new(-1e-9 * Matrix::<7>::identity(), f.goal).unwrap();
    let mut seen = Vec::new();
    let cases: [(bool, study::RobotField, &dyn cdf::PointConfigField, _); 3] = [
        (true, study::RobotField::Cdf, &held, &stage.hulls),
        (false, study::RobotField::Cdf, &bare, &f.hulls),
        (true, study::RobotField::CdfNetLever, &lever, &stage.hulls),
    ];
    for (attached, kind, field, hulls) in cases {
        let spec = RolloutSpec {
            attached,
            field: kind,
            ..spec
        };
        let mut cloud = Vec::new();
        let rollout = study::run(
            &with_cdf,
            &stage,
            &camera,
            &view,
            &slow,
            &short,
            &spec,
            &mut |v| {
                if v.cycle.t == 0.0 {
                    cloud = v.cloud.to_vec();
                }
            },
        )
        .unwrap();
        // The field at the start, independently: the CDF the rollout's attachment names, at
        // the cloud point nearest the robot's (and the plate's) surface samples.
        let cloud_kept = cloud.clone();
        let mut nearest = kinematics_panda::NearestFirstCloud::new(
            &f.meshes,
            cloud,
            study::NEAREST_SAMPLES,
            short.seed,
        )
        .unwrap();
        let at_start = if kind == study::RobotField::CdfNetLever {
            // The links by the bare field at the point nearest them, the plate over every
            // point.
            cdf::HeldCloud {
                held: &lever,
                links: cdf::CdfNearestFirst {
                    cdf: &bare as &dyn cdf::PointConfigField,
                    panda: &f.panda,
                    hulls: &f.hulls,
                    cloud: &nearest,
                },
                points: &cloud_kept,
            }
            .distance_and_grad_q(&f.start)
            .0
        } else {
            if attached {
                let plate =
                    study::held_samples(&f.script, study::HELD_SAMPLES, short.seed).unwrap();
                nearest.add_samples(tcp, plate).unwrap();
            }
            cdf::CdfNearestFirst {
                cdf: field,
                panda: &f.panda,
                hulls,
                cloud: &nearest,
            }
            .distance_and_grad_q(&f.start)
            .0
        };
        // In radians, from a point the small CDF knows (not its "nothing known").
        let gamma = rollout.cycles[0].gamma;
        assert!(at_start < cdf::NO_TOUCH, "attached {attached}: {at_start}");
        assert!(
            (gamma - at_start).abs() < 1e-6,
            "attached {attached}: {gamma} vs {at_start}"
        );
        seen.push(at_start);
    }
    // The plate's sets change the field: the two rollouts did not ask the same one.
    assert!((seen[0] - seen[1]).abs() > 1e-3, "{seen:?}");
    // The lever term is another field again (a loop that asked the sets would fail above).
    assert!((seen[2] - seen[0]).abs() > 1e-3, "{seen:?}");
}

/// PLACE PLATE's stage whose avoidance sees only a stack of three cups 40 cm beyond the hand
/// at the start (away from the base), sampled every 2 cm (the truth keeps the kitchen).
pub(crate) fn cups_beyond_the_hand(f: &Fixture, r: &Robot<'_>) -> Stage {
    let mut stage = Stage::new(r, &f.kitchen, &f.script, &[]).unwrap();
    let poses = f.panda.forward_kinematics(&f.start);
    let hand = poses
        .get(f.panda.link("panda_hand_tcp").unwrap())
        .translation
        .vector;
    let out = nalgebra::Vector3::new(hand.x, hand.y, 0.0).normalize();
    let at = hand + 0.4 * out;
    let cups = Scene::from_spec(scene::SceneSpec {
        version: scene::FORMAT_VERSION,
        bodies: vec![kitchen::stacked_cups("cups", [at.x, at.y, at.z - 0.05], 3)],
    })
    .unwrap();
    stage.posed = cups.posed(&scene::SceneState::new()).unwrap();
    stage.exact_spacing = 0.02;
    stage
}

/// The robot field's barrier's `t_save` (m).
const BARRIER_T_SAVE: f64 = study::BARRIER.t_save;

#[test]
fn the_baselines_run_in_joint_space_over_the_robot_field() {
    use fields::ConfigDistanceField;
    let f = fixture();
    let r = robot(f);
    // The avoidance sees one stack of cups 40 cm beyond the hand (away from the base),
    // sampled exactly (the truth keeps the kitchen).
    let stage = cups_beyond_the_hand(f, &r);
    let camera = study::camera(&f.panda, 3).unwrap();
    let view = camera.self_view(&f.panda, &stage.hulls).unwrap();
    let short = Task {
        time_limit: 0.4,
        ..task(f)
    };
    // The arm barely moves: the first cycle's Γ is the field at the start.
    let slow = LinearSystem::new(-1e-9 * Matrix::<7>::identity(), f.goal).unwrap();
    for method in [Method::Mm, Method::Arpf, Method::Dt] {
        let spec = RolloutSpec {
            exact_cloud: true,
            ..spec(method, TrackerKind::Ideal)
        };
        let mut cloud = Vec::new();
        let rollout = study::run(&r, &stage, &camera, &view, &slow, &short, &spec, &mut |v| {
            if v.cycle.t == 0.0 {
                cloud = v.cloud.to_vec();
            }
        })
        .unwrap();
        assert!(
            rollout.stopped.is_none(),
            "{method:?}: {:?}",
            rollout.stopped
        );
        let at_start = kinematics_panda::RobotCloudDistance {
            panda: &f.panda,
            rdf: stage.robot_field(true),
            points: &cloud,
            parallel: false,
            runs: None,
        }
        .distance_and_grad_q(&f.start)
        .0;
        let gamma = rollout.cycles[0].gamma;
        assert!(at_start > BARRIER_T_SAVE, "{method:?}: {at_start}");
        // The method itself ran (no fallback), over the distance the loop was given.
        assert!(
            rollout.cycles[0].flags.is_empty(),
            "{method:?}: {:?}",
            rollout.cycles[0].flags
        );
        assert!(
            (gamma - at_start).abs() < 1e-6,
            "{method:?}: {gamma} vs {at_start}"
        );
        for c in &rollout.cycles {
            assert!(c.reference.iter().all(|v| v.is_finite()), "{method:?}");
        }
    }
}
