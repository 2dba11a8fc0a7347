//! Inverse kinematics: round trips through the forward kinematics, limits, unreachable
//! targets.

use super::*;
use crate::{IkConfig, Pose, orientation};
use rand::{Rng, SeedableRng};

fn ready() -> Vector<ARM_JOINTS> {
    Vector::<ARM_JOINTS>::from_column_slice(&IkConfig::default().rest)
}

#[test]
fn poses_of_random_configurations_are_reached_within_the_limits() {
    let p = Panda::new();
    let tcp = p.link("panda_hand_tcp").unwrap();
    let config = IkConfig::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut solved = 0;
    for _ in 0..30 {
        // A configuration near the ready pose, and the IK started from the ready pose.
        let q_true = ready() + Vector::<ARM_JOINTS>::from_fn(|_, _| rng.random_range(-0.6..0.6));
        let q_true = Vector::<ARM_JOINTS>::from_fn(|i, _| {
            let [lo, hi] = p.limits()[i];
            q_true[i].clamp(lo + 0.1, hi - 0.1)
        });
        let target: Pose = *p.forward_kinematics(&q_true).get(tcp);
        let s = p
            .inverse_kinematics(tcp, &target, &ready(), &config)
            .unwrap();
        // The residual, measured again through the forward kinematics.
        let reached = p.forward_kinematics(&s.q);
        let got = reached.get(tcp);
        let dp = (got.translation.vector - target.translation.vector).norm();
        let da = got.rotation.angle_to(&target.rotation);
        assert!(dp < 1e-4 && da < 1e-4, "{dp} m, {da} rad");
        for (i, [lo, hi]) in p.limits().iter().enumerate() {
            assert!(
                s.q[i] >= lo + config.limit_margin - 1e-12
                    && s.q[i] <= hi - config.limit_margin + 1e-12
            );
        }
        solved += 1;
    }
    assert_eq!(solved, 30);
}

#[test]
fn an_unreachable_target_is_an_error_that_says_how_far_off() {
    let p = Panda::new();
    let tcp = p.link("panda_hand_tcp").unwrap();
    let far = Pose::translation(1.5, 0.0, 0.3);
    let e = p
        .inverse_kinematics(tcp, &far, &ready(), &IkConfig::default())
        .unwrap_err();
    assert!(
        matches!(e, PandaError::Unreachable(_)) && e.to_string().contains("mm"),
        "{e}"
    );
    let nan = Pose::translation(f64::NAN, 0.0, 0.3);
    assert!(
        p.inverse_kinematics(tcp, &nan, &ready(), &IkConfig::default())
            .is_err()
    );
}

#[test]
fn an_orientation_points_the_approach_axis_and_keeps_x_near_the_hint() {
    let approach = Vector3::new(1.0, 0.0, -1.0);
    let r = orientation(&approach, &Vector3::y()).unwrap();
    assert!((r * Vector3::z() - approach.normalize()).norm() < 1e-12);
    assert!((r * Vector3::x() - Vector3::y()).norm() < 1e-12);
    assert!(orientation(&Vector3::z(), &Vector3::z()).is_none());
}
