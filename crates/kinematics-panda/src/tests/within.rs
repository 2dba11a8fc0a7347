//! The threshold question `Γ_R ≤ d` ([`RobotSdf::within`]) against the minimum the query
//! finds, with and without a held plate, near the links, beyond the query's range and at
//! non-finite points.

use super::rdf::{fitted, ready};
use super::*;
use std::sync::Arc;

/// The small fit holding a plate (radius 12 cm, 1 cm thick) 12 cm in front of the hand.
pub(super) fn holding() -> &'static crate::RobotSdf {
    static HELD: std::sync::OnceLock<crate::RobotSdf> = std::sync::OnceLock::new();
    HELD.get_or_init(|| {
        let (p, _, rdf) = fitted();
        let mut with_plate = rdf.clone();
        with_plate
            .attach(crate::Attached {
                name: "plate".into(),
                link: p.link("panda_hand").unwrap(),
                link_from_object: crate::Pose::translation(0.0, 0.0, 0.12),
                radius: 0.121,
                field: Arc::new(fields::Cylinder::new(0.12, 0.005).unwrap()),
            })
            .unwrap();
        with_plate
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Near a link (its origin moved by up to 15 cm), the answer is the query's at every
    /// threshold, on the bare robot and holding the plate.
    #[test]
    fn within_answers_as_the_query_does(
        dq in prop::array::uniform7(-0.5f64..0.5),
        link in 0usize..11,
        offset in prop::array::uniform3(-0.15f64..0.15),
        d in -0.02f64..0.1,
        held in any::<bool>(),
    ) {
        let (p, _, bare) = fitted();
        let rdf = if held { holding() } else { bare };
        let q = ready() + Vector::<ARM_JOINTS>::from(dq);
        let poses = p.forward_kinematics(&q);
        let origin = poses.get(rdf.links()[link].link).translation.vector;
        let x = Point3::from(origin + nalgebra::Vector3::from(offset));
        let distance = rdf.query(p, &poses, &x).distance;
        prop_assert_eq!(rdf.within(p, &poses, &x, d), distance <= d, "Γ {} at d {}", distance, d);
        // At the query's own value the point is within, just below it not.
        prop_assert!(rdf.within(p, &poses, &x, distance));
        prop_assert!(!rdf.within(p, &poses, &x, distance - 1e-9 * (1.0 + distance.abs())));
    }
}

#[test]
fn within_answers_as_the_query_does_far_away_and_at_non_finite_points() {
    let (p, _, rdf) = fitted();
    let poses = p.forward_kinematics(&ready());
    for rdf in [rdf, holding()] {
        // Beyond the query's range: its far lower bound.
        let far = Point3::new(2.0 * crate::QUERY_RANGE, 0.0, 0.0);
        let distance = rdf.query(p, &poses, &far).distance;
        assert!(distance > crate::QUERY_RANGE);
        assert!(rdf.within(p, &poses, &far, distance));
        assert!(!rdf.within(p, &poses, &far, 0.9 * distance));
        // A non-finite point is infinitely far: within only an infinite threshold.
        for bad in [f64::NAN, f64::INFINITY] {
            let x = Point3::new(bad, 0.0, 0.0);
            assert!(!rdf.within(p, &poses, &x, 1e9));
            assert!(rdf.within(p, &poses, &x, f64::INFINITY));
        }
    }
}
