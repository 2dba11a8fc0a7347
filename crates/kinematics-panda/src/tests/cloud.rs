//! The sequential cloud search with its runs of points pruned together ([`RobotSdf::cloud_query`])
//! against every point evaluated: the same point (the lowest index at the exact minimum) and
//! the same query, to the bit, on clouds sorted as a voxel map sorts them and on shuffled
//! ones, with exact ties, points that are not finite, and the robot bare and holding a plate.

use super::rdf::{fitted, ready};
use super::within::holding;
use super::*;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};

/// `n` points of a seeded scene about the arm: blobs of up to 40 points 2 cm apart (a voxel
/// map's grid), some within a few centimetres of the arm, each blob's points consecutive (as
/// a map's order keeps neighbours together), or shuffled.
fn scene_cloud(seed: u64, n: usize, in_blobs: bool) -> Vec<Point3<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut points = Vec::with_capacity(n);
    while points.len() < n {
        let c = Point3::new(
            rng.random_range(-0.6..0.9),
            rng.random_range(-0.6..0.6),
            rng.random_range(-0.1..1.2),
        );
        for _ in 0..rng.random_range(1..40) {
            let cell = nalgebra::Vector3::from_fn(|_, _| f64::from(rng.random_range(-3i32..=3)));
            let jitter = nalgebra::Vector3::from_fn(|_, _| rng.random_range(-0.005..0.005));
            points.push(c + 0.02 * cell + jitter);
            if points.len() == n {
                break;
            }
        }
    }
    if !in_blobs {
        points.shuffle(&mut rng);
    }
    points
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The blocked search finds the point every point's evaluation finds, with the same query,
    /// and so does the parallel search.
    #[test]
    fn the_blocked_search_equals_the_search_point_by_point(
        dq in prop::array::uniform7(-0.6f64..0.6),
        seed in 0u64..1000,
        n in 1usize..700,
        in_blobs in any::<bool>(),
        held in any::<bool>(),
        tie in any::<bool>(),
        odd in 0usize..3,
    ) {
        let (p, _, bare) = fitted();
        let rdf = if held { holding() } else { bare };
        let q = ready() + Vector::<ARM_JOINTS>::from(dq);
        let poses = p.forward_kinematics(&q);
        let mut cloud = scene_cloud(seed, n, in_blobs);
        if tie && n > 2 {
            // The nearest point copied to the end and into the first block: exact ties.
            let (k, _) = rdf.cloud_query_exhaustive(p, &poses, &cloud).unwrap();
            let x = cloud[k];
            cloud.push(x);
            cloud[n / 3] = x;
        }
        match odd {
            1 => cloud.push(Point3::new(f64::NAN, 0.1, 0.2)),
            2 => cloud.insert(n / 2, Point3::new(f64::INFINITY, 0.0, 0.5)),
            _ => {}
        }
        let blocked = rdf.cloud_query(p, &poses, &cloud);
        let reference = rdf.cloud_query_exhaustive(p, &poses, &cloud);
        prop_assert_eq!(blocked, reference);
        let counted = rdf.cloud_query_counted(p, &poses, &cloud).map(|(k, r, _)| (k, r));
        prop_assert_eq!(counted, reference);
        prop_assert_eq!(rdf.cloud_query_par(p, &poses, &cloud), reference);
        // The runs made once, and asked at this configuration and at another: the same as
        // the search that makes them as it goes.
        let runs = crate::CloudRuns::new(&cloud);
        prop_assert_eq!(rdf.cloud_query_runs(p, &poses, &runs), reference);
        let other = p.forward_kinematics(&ready());
        prop_assert_eq!(
            rdf.cloud_query_runs(p, &other, &runs),
            rdf.cloud_query(p, &other, &cloud)
        );
    }
}

/// The cloud distance uses its runs only if they are of its own points: runs of another
/// cloud of the same length are ignored, and the answer is still its points'.
#[test]
fn the_cloud_distance_ignores_runs_of_other_points() {
    use fields::ConfigDistanceField;
    let (p, _, rdf) = fitted();
    let q = ready();
    let poses = p.forward_kinematics(&q);
    let near = scene_cloud(3, 300, true);
    let far: Vec<Point3<f64>> = near
        .iter()
        .map(|x| Point3::new(x.x + 3.0, x.y, x.z))
        .collect();
    let (runs_near, runs_far) = (crate::CloudRuns::new(&near), crate::CloudRuns::new(&far));
    let field = |runs| crate::RobotCloudDistance {
        panda: p,
        rdf,
        points: &near,
        parallel: false,
        runs,
    };
    let expected = rdf.cloud_query(p, &poses, &near).unwrap().1;
    for runs in [None, Some(&runs_near), Some(&runs_far)] {
        let (v, g) = field(runs).distance_and_grad_q(&q);
        assert_eq!((v, g), (expected.distance, expected.grad_q));
    }
    // Pruned by the far cloud's balls, the near points would all be skipped.
    assert!(expected.distance < 1.0, "{}", expected.distance);
}

#[test]
fn runs_of_far_points_are_skipped_whole() {
    // A scene of 2 000 points in blobs about the arm, and the same with 2 000 more in blobs a
    // metre and more beyond its reach: the far runs are skipped whole, so the search visits
    // no more points (each with its sphere bounds) than without them. Shuffled, the far
    // points fall into runs with near ones, and most are searched.
    let (p, _, rdf) = fitted();
    let poses = p.forward_kinematics(&ready());
    let near = scene_cloud(7, 2000, true);
    let far: Vec<Point3<f64>> = scene_cloud(8, 2000, true)
        .iter()
        .map(|x| Point3::new(x.x.abs() + 2.0, x.y, x.z))
        .collect();
    let both = [near.clone(), far].concat();
    let mut shuffled = both.clone();
    shuffled.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(1));
    let mut searched = Vec::new();
    for c in [&near, &both, &shuffled] {
        let (k, r, work) = rdf.cloud_query_counted(p, &poses, c).unwrap();
        assert_eq!(rdf.cloud_query_exhaustive(p, &poses, c), Some((k, r)));
        assert!(work.blocks <= 2 * c.len().div_ceil(16) as u64, "{work:?}");
        searched.push(work.spheres);
    }
    assert_eq!(searched[0], searched[1], "{searched:?}");
    assert!(searched[2] > 2 * searched[1], "{searched:?}");
}
