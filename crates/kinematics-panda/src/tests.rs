use nalgebra::{Point3, Vector3};
use proptest::prelude::*;

use crate::{ARM_JOINTS, Panda, PandaError};
use fields::{Matrix, Vector};

fn within_limits() -> impl Strategy<Value = Vector<ARM_JOINTS>> {
    let panda = Panda::new();
    let l = *panda.limits();
    proptest::collection::vec(0.0..1.0f64, ARM_JOINTS).prop_map(move |u| {
        Vector::<ARM_JOINTS>::from_fn(|i, _| l[i][0] + u[i] * (l[i][1] - l[i][0]))
    })
}

#[test]
fn the_vendored_urdf_is_the_panda() {
    let p = Panda::new();
    assert_eq!(p.link_names().len(), 13);
    assert_eq!(
        p.joint_names(),
        (1..=7)
            .map(|i| format!("panda_joint{i}"))
            .collect::<Vec<_>>()
    );
    assert_eq!(p.limits()[3], [-3.0718, -0.0698]);
    assert_eq!(p.limits()[5], [-0.0175, 3.7525]);
    assert_eq!(
        p.velocity_limits(),
        &[2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
    );
    assert_eq!(p.finger_opening(), 0.04);
    // Collision meshes: link0..7, hand, and both fingers via finger.stl.
    let meshes: Vec<_> = p
        .link_names()
        .iter()
        .filter_map(|n| p.collision_mesh(p.link(n).unwrap()).map(|m| m.file.clone()))
        .collect();
    assert_eq!(meshes.len(), 11, "{meshes:?}");
    assert_eq!(meshes.iter().filter(|m| *m == "finger.stl").count(), 2);
    let right = p
        .collision_mesh(p.link("panda_rightfinger").unwrap())
        .unwrap();
    assert!((right.origin.rotation.angle() - std::f64::consts::PI).abs() < 1e-12);
}

#[test]
fn configurations_are_checked() {
    let p = Panda::new();
    let ok = [0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0];
    assert!(p.config(&ok).is_ok());
    assert_eq!(
        p.config(&ok[..6]),
        Err(PandaError::WrongLength {
            expected: 7,
            actual: 6
        })
    );
    let mut nan = ok;
    nan[2] = f64::NAN;
    assert!(matches!(
        p.config(&nan),
        Err(PandaError::NonFinite { joint: 2, .. })
    ));
    let mut out = ok;
    out[3] = 0.0; // joint 4's upper limit is −0.0698
    let e = p.config(&out).unwrap_err();
    assert!(matches!(e, PandaError::OutsideLimits { joint: 3, .. }));
    assert!(e.to_string().contains("panda_joint4"), "{e}");
    let mut p2 = p.clone();
    assert!(p2.set_finger_opening(0.05).is_err());
    assert!(p2.set_finger_opening(0.01).is_ok());
    assert!(matches!(
        p.link("panda_link9"),
        Err(PandaError::UnknownLink(_))
    ));
}

#[test]
fn bad_descriptions_are_typed_errors() {
    assert!(matches!(
        Panda::from_urdf("<robot"),
        Err(PandaError::Urdf(_))
    ));
    // Six arm joints: drop panda_joint7's revolute type.
    let six = crate::PANDA_URDF.replacen(
        r#"<joint name="panda_joint7" type="revolute">"#,
        r#"<joint name="panda_joint7" type="fixed">"#,
        1,
    );
    assert_ne!(six, crate::PANDA_URDF);
    assert!(matches!(
        Panda::from_urdf(&six),
        Err(PandaError::Description(_))
    ));
    let continuous = crate::PANDA_URDF.replacen(
        r#"<joint name="panda_joint7" type="revolute">"#,
        r#"<joint name="panda_joint7" type="continuous">"#,
        1,
    );
    assert!(matches!(
        Panda::from_urdf(&continuous),
        Err(PandaError::Description(_))
    ));
}

#[test]
fn the_zero_pose_matches_the_urdf_offsets() {
    // q = 0 (joint 4 at its limit would change it; the kinematics accept any angle): the flange
    // sits at x = 0.0825 − 0.0825 + 0.088 = 0.088, z = 0.333 + 0.316 + 0.384 − 0.107 = 0.926.
    let p = Panda::new();
    let poses = p.forward_kinematics(&Vector::<ARM_JOINTS>::zeros());
    let flange = poses.get(p.link("panda_link8").unwrap()).translation.vector;
    assert!(
        (flange - Vector3::new(0.088, 0.0, 0.926)).norm() < 1e-12,
        "{flange}"
    );
    let tcp = poses
        .get(p.link("panda_hand_tcp").unwrap())
        .translation
        .vector;
    assert!(
        (tcp - Vector3::new(0.088, 0.0, 0.926 - 0.1034)).norm() < 1e-12,
        "{tcp}"
    );
    // The hand is the flange turned by −π/4 about its z axis (which points down here).
    let (hand, fl) = (
        poses.get(p.link("panda_hand").unwrap()),
        poses.get(p.link("panda_link8").unwrap()),
    );
    let rel = fl.inverse() * hand;
    assert!((rel.rotation.angle() - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
}

proptest! {
    #[test]
    fn jacobians_match_finite_differences_of_the_poses(q in within_limits()) {
        let p = Panda::new();
        let poses = p.forward_kinematics(&q);
        for name in ["panda_link3", "panda_link7", "panda_hand_tcp", "panda_leftfinger"] {
            let link = p.link(name).unwrap();
            // A point fixed in the link, away from its origin.
            let local = Point3::new(0.03, -0.02, 0.05);
            let world = poses.get(link) * local;
            let j = p.point_jacobian(&poses, link, &world);
            let h = 1e-7;
            for i in 0..ARM_JOINTS {
                let (mut qp, mut qm) = (q, q);
                qp[i] += h;
                qm[i] -= h;
                let (pp, pm) = (p.forward_kinematics(&qp), p.forward_kinematics(&qm));
                let dv = ((pp.get(link) * local) - (pm.get(link) * local)) / (2.0 * h);
                prop_assert!((j.fixed_view::<3, 1>(0, i) - dv).norm() < 1e-7, "{name} joint {i}");
                // Angular part: R_+ R_-ᵀ ≈ exp(2h [ω]).
                let dr = pp.get(link).rotation * pm.get(link).rotation.inverse();
                let w = dr.scaled_axis() / (2.0 * h);
                prop_assert!((j.fixed_view::<3, 1>(3, i) - w).norm() < 1e-6, "{name} joint {i}");
            }
            // The origin Jacobian is the point Jacobian at the origin.
            let origin = Point3::from(poses.get(link).translation.vector);
            prop_assert_eq!(p.jacobian(&poses, link), p.point_jacobian(&poses, link, &origin));
        }
    }
}

#[test]
fn only_the_joints_before_a_link_move_it() {
    let p = Panda::new();
    let link3 = p.link("panda_link3").unwrap();
    assert!((0..3).all(|i| p.moves(i, link3)) && (3..7).all(|i| !p.moves(i, link3)));
    assert!((0..7).all(|i| !p.moves(i, p.link("panda_link0").unwrap())));
    assert!((0..7).all(|i| p.moves(i, p.link("panda_hand_tcp").unwrap())));
}

mod cloud;
mod far;
mod fixed;
mod geometry;
mod hulls;
mod ik;
mod rdf;
mod within;
