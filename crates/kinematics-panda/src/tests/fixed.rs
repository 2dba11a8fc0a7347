//! The field without the links that never move ([`RobotSdf::without_links`]): a point by the
//! base no longer stands for the cloud, and wherever a moving link is nearest it answers the
//! same to the bit.

use super::rdf::{fitted, ready};
use super::*;
use crate::LinkId;
use rand::{Rng, SeedableRng};

fn base(p: &Panda) -> LinkId {
    p.link("panda_link0").unwrap()
}

#[test]
fn a_point_by_the_base_hides_the_cloud_from_the_whole_robot_only() {
    let (p, meshes, rdf) = fitted();
    let moving = rdf.without_links(&[base(p)]).unwrap();
    assert_eq!(moving.links().len(), rdf.links().len() - 1);
    assert!(moving.links().iter().all(|l| l.link != base(p)));
    // The kept links keep their bounds: the same field as one built from them alone.
    let kept: Vec<_> = rdf
        .links()
        .iter()
        .filter(|l| l.link != base(p))
        .cloned()
        .collect();
    assert_eq!(moving, crate::RobotSdf::from_links(kept).unwrap());
    let q = ready();
    let poses = p.forward_kinematics(&q);
    // The kitchen's pedestal top, 1 cm below the base and 11 cm off its axis (where the
    // study's maps had it), and an obstacle 8 cm in front of the hand.
    let tcp = poses
        .get(p.link("panda_hand_tcp").unwrap())
        .translation
        .vector;
    let obstacle = Point3::from(tcp + nalgebra::Vector3::new(0.08, 0.0, 0.0));
    let points = [Point3::new(0.026, -0.114, -0.01), obstacle];
    let (k, whole) = rdf.cloud_query(p, &poses, &points).unwrap();
    assert_eq!((k, whole.link), (0, base(p)));
    assert_eq!(
        whole.grad_q,
        Vector::<ARM_JOINTS>::zeros(),
        "the base never moves"
    );
    let (k, near) = moving.cloud_query(p, &poses, &points).unwrap();
    assert_eq!(k, 1, "the obstacle, {} m away", near.distance);
    assert!(near.distance > whole.distance);
    assert!(near.grad_q.norm() > 0.1, "{:?}", near.grad_q);
    // Its exact distance agrees.
    let (exact, _) = meshes.distance(&poses, &obstacle);
    assert!(
        (near.distance - exact).abs() < 0.01,
        "{} vs {exact}",
        near.distance
    );
}

#[test]
fn nothing_is_left_without_every_link() {
    let (_, _, rdf) = fitted();
    let all: Vec<LinkId> = rdf.links().iter().map(|l| l.link).collect();
    assert!(rdf.without_links(&all).is_err());
}

#[test]
fn nearest_first_drops_the_base_samples_and_keeps_the_others() {
    let (p, meshes, _) = fitted();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let points: Vec<Point3<f64>> = (0..50)
        .map(|_| Point3::new(rng.random_range(-0.5..0.8), 0.0, rng.random_range(0.0..1.0)))
        .collect();
    let whole = crate::NearestFirstCloud::new(meshes, points.clone(), 4, 9).unwrap();
    let moving = crate::NearestFirstCloud::new(meshes, points, 4, 9)
        .unwrap()
        .without_links(&[base(p)])
        .unwrap();
    let kept: Vec<_> = whole
        .samples()
        .iter()
        .filter(|(l, _)| *l != base(p))
        .copied()
        .collect();
    assert_eq!(moving.samples(), kept.as_slice());
    assert_eq!(kept.len(), 4 * (meshes.links().len() - 1));
    // Without every link's samples there is nothing to search from.
    let all: Vec<LinkId> = meshes.links().iter().map(|m| m.link).collect();
    assert!(whole.without_links(&all).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Seeded clouds about the arm and the floor: where a moving link is nearest, the field
    /// without the base gives the same point and query to the bit; where the base is, a
    /// moving link's point at least as far.
    #[test]
    fn without_the_base_the_search_changes_only_where_the_base_was_nearest(
        seed in 0u64..10_000,
        dq in proptest::collection::vec(-0.6..0.6f64, ARM_JOINTS),
    ) {
        let (p, _, rdf) = fitted();
        let moving = rdf.without_links(&[base(p)]).unwrap();
        let q = ready() + Vector::<ARM_JOINTS>::from_column_slice(&dq);
        let poses = p.forward_kinematics(&q);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let points: Vec<Point3<f64>> = (0..60)
            .map(|_| {
                Point3::new(
                    rng.random_range(-0.4..0.9),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.05..1.0),
                )
            })
            .collect();
        let (k, whole) = rdf.cloud_query(p, &poses, &points).unwrap();
        let (j, near) = moving.cloud_query(p, &poses, &points).unwrap();
        if whole.link == base(p) {
            prop_assert!(near.link != base(p));
            prop_assert!(near.distance >= whole.distance);
        } else {
            prop_assert_eq!(j, k);
            prop_assert_eq!(near, whole);
        }
    }
}
