//! The robot field's query domain: non-finite points, and the finite lower bound beyond
//! `QUERY_RANGE` (decision 0010, "Far points").

use super::rdf::{fitted, ready};
use super::*;

#[test]
fn non_finite_points_are_infinitely_far_with_zero_gradients() {
    let (p, _, rdf) = fitted();
    let poses = p.forward_kinematics(&ready());
    for x in [
        Point3::new(f64::NAN, 0.0, 0.0),
        Point3::new(0.0, f64::INFINITY, 0.0),
    ] {
        let jet = rdf.query_with_hessian(p, &poses, &x);
        assert_eq!(jet.query.distance, f64::INFINITY, "{x}");
        assert_eq!(jet.query.grad_x, nalgebra::Vector3::zeros(), "{x}");
        assert!(jet.query.grad_q.iter().all(|g| *g == 0.0), "{x}");
        assert!(jet.hess_q.iter().all(|h| *h == 0.0), "{x}");
    }
}

#[test]
fn beyond_the_query_range_the_answer_is_a_close_lower_bound_of_the_exact_distance() {
    // Beyond ~1e154 m the squared distances overflowed and the search panicked; then the
    // answer was +∞. Now it is the parts' nearest bounding ball: below the exact mesh
    // distance, and within the balls' size of it.
    let (p, meshes, rdf) = fitted();
    let q = ready();
    let poses = p.forward_kinematics(&q);
    for x in [
        Point3::new(crate::QUERY_RANGE * 1.01, 0.0, 0.0),
        Point3::new(-80.0, 70.0, -20.0),
        Point3::new(0.0, 150.0, 300.0),
    ] {
        let far = rdf.query(p, &poses, &x);
        let (exact, _) = meshes.distance(&poses, &x);
        assert!(
            far.distance <= exact && far.distance > exact - 0.5,
            "{x}: {} vs exact {exact}",
            far.distance
        );
        assert!((far.grad_x.norm() - 1.0).abs() < 1e-12);
        // The gradient points away from the robot.
        assert!(far.grad_x.dot(&x.coords.normalize()) > 0.99);
    }
    let inside = Point3::new(crate::QUERY_RANGE * 0.99, 0.0, 0.0);
    let q = rdf.query(p, &poses, &inside);
    assert!(
        q.distance.is_finite() && q.distance > 90.0,
        "{}",
        q.distance
    );
    assert!((q.grad_x.norm() - 1.0).abs() < 1e-3, "{}", q.grad_x.norm());
}

#[test]
fn the_far_answer_has_exact_derivatives_in_the_point_and_the_joints() {
    use std::sync::Arc;
    let (p, _, rdf) = fitted();
    let mut with_tray = rdf.clone();
    let hand = p.link("panda_hand").unwrap();
    with_tray
        .attach(crate::Attached {
            // A tray, large enough that its ball is the nearest part far away.
            name: "tray".into(),
            link: hand,
            link_from_object: crate::Pose::translation(0.0, 0.0, 0.3),
            radius: 0.5,
            field: Arc::new(fields::Cylinder::new(0.5, 0.005).unwrap()),
        })
        .unwrap();
    let q = ready() + Vector::<ARM_JOINTS>::from_fn(|i, _| 0.1 * i as f64 - 0.2);
    let h = 1e-5;
    // Far along the direction of the hand, where the hand's (or the plate's) ball is nearest
    // and the bound moves with the joints.
    let tcp = p
        .forward_kinematics(&q)
        .get(p.link("panda_hand_tcp").unwrap())
        .translation
        .vector;
    let x = Point3::from(tcp.normalize() * 150.0);
    for (field, part) in [(&with_tray, Some(0)), (rdf, None)] {
        let jet = field.query_with_hessian(p, &p.forward_kinematics(&q), &x);
        assert_eq!(jet.query.attached, part, "{:?}", jet.query);
        assert_ne!(
            jet.query.link,
            rdf.links()[0].link,
            "the base does not move"
        );
        let at = |q: &Vector<ARM_JOINTS>| field.query(p, &p.forward_kinematics(q), &x);
        let (mut g_fd, mut h_fd) = (Vector::<ARM_JOINTS>::zeros(), Matrix::<ARM_JOINTS>::zeros());
        for i in 0..ARM_JOINTS {
            let (mut qp, mut qm) = (q, q);
            qp[i] += h;
            qm[i] -= h;
            let (rp, rm) = (at(&qp), at(&qm));
            g_fd[i] = (rp.distance - rm.distance) / (2.0 * h);
            h_fd.set_column(i, &((rp.grad_q - rm.grad_q) / (2.0 * h)));
        }
        assert!(jet.query.grad_q.norm() > 0.01, "{}", jet.query.grad_q);
        assert!(
            (jet.query.grad_q - g_fd).norm() < 1e-7,
            "{x}: {} vs {g_fd}",
            jet.query.grad_q
        );
        assert!(
            (jet.hess_q - h_fd).norm() < 1e-7 * (1.0 + h_fd.norm()),
            "{x}: {} vs {h_fd}",
            jet.hess_q
        );
        let mut gx_fd = nalgebra::Vector3::zeros();
        for k in 0..3 {
            let (mut xp, mut xm) = (x, x);
            xp[k] += h;
            xm[k] -= h;
            let poses = p.forward_kinematics(&q);
            gx_fd[k] = (field.query(p, &poses, &xp).distance
                - field.query(p, &poses, &xm).distance)
                / (2.0 * h);
        }
        assert!((jet.query.grad_x - gx_fd).norm() < 1e-7, "{gx_fd}");
    }
    // A bounding radius must be a length.
    let mut bad = rdf.clone();
    let err = bad
        .attach(crate::Attached {
            name: "cup".into(),
            link: hand,
            link_from_object: crate::Pose::identity(),
            radius: f64::NAN,
            field: Arc::new(fields::Cylinder::new(0.04, 0.05).unwrap()),
        })
        .unwrap_err();
    assert!(err.to_string().contains("cup"), "{err}");
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]
    #[test]
    fn every_finite_point_has_a_finite_answer(
        x in fields::testing::any_finite(),
        y in fields::testing::any_finite(),
        z in fields::testing::any_finite(),
    ) {
        let (p, _, rdf) = fitted();
        let poses = p.forward_kinematics(&ready());
        let jet = rdf.query_with_hessian(p, &poses, &Point3::new(x, y, z));
        proptest::prop_assert!(jet.query.distance.is_finite(), "{:?}", jet.query);
        proptest::prop_assert!(jet.query.grad_x.iter().all(|v| v.is_finite()));
        proptest::prop_assert!(jet.query.grad_q.iter().all(|v| v.is_finite()));
        proptest::prop_assert!(jet.hess_q.iter().all(|v| v.is_finite()));
    }
}
