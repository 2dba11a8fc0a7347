//! The depth camera against analytic answers, its noise statistics and determinism, the
//! voxel map and the nearest-point tree, and the parts as parry shapes.

use fields::DistanceField;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::math::Vector as PVec;
use proptest::prelude::*;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use scene::{
    BodySpec, CloudMap, DepthCamera, DepthNoise, Intrinsics, JointSpec, NOTHING, NearestPoints,
    PartSpec, PoseSpec, PosedScene, RayTarget, Scene, SceneSpec, SceneState, ShapeSpec, VOXEL,
    kitchen,
};

fn one_body(parts: Vec<(ShapeSpec, PoseSpec)>) -> PosedScene {
    let spec = SceneSpec {
        version: scene::FORMAT_VERSION,
        bodies: vec![BodySpec {
            name: "things".into(),
            parent: None,
            pose: PoseSpec::default(),
            joint: JointSpec::Fixed,
            parts: parts
                .into_iter()
                .enumerate()
                .map(|(k, (shape, pose))| PartSpec {
                    name: format!("p{k}"),
                    shape,
                    pose,
                })
                .collect(),
        }],
    };
    Scene::from_spec(spec)
        .unwrap()
        .posed(&SceneState::new())
        .unwrap()
}

/// A noiseless camera with a small image.
fn exact(width: usize, height: usize) -> DepthCamera {
    DepthCamera {
        intrinsics: Intrinsics::from_fov(width, height, 1.2, 0.9).unwrap(),
        min_depth: 0.05,
        max_depth: 5.0,
        max_incidence: 89f64.to_radians(),
        noise: None,
    }
}

/// A camera at `at` looking along +x (camera z = world x, camera x = world −y, y = world −z).
fn looking_along_x(at: Vector3<f64>) -> Isometry3<f64> {
    let r =
        nalgebra::Rotation3::from_basis_unchecked(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
    Isometry3::from_parts(
        Translation3::from(at),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

#[test]
fn the_d435_modes_have_its_field_of_view() {
    let full = Intrinsics::d435();
    assert_eq!((full.width, full.height), (848, 480));
    let hfov = 2.0 * (full.width as f64 / 2.0 / full.fx).atan();
    assert!((hfov.to_degrees() - 87.0).abs() < 1e-9);
    let small = full.decimated(4).unwrap();
    assert_eq!((small.width, small.height), (212, 120));
    // The same rays through the corners of the image.
    let a = full.ray(0, 0) - Vector3::new(0.5 / full.fx, 0.5 / full.fy, 0.0);
    let b = small.ray(0, 0) - Vector3::new(0.5 / small.fx, 0.5 / small.fy, 0.0);
    assert!((a - b).norm() < 1e-12);
    assert!(full.decimated(0).is_err() && full.decimated(5).is_err());
    assert!(Intrinsics::from_fov(0, 10, 1.0, 1.0).is_err());
    assert!(Intrinsics::from_fov(10, 10, f64::NAN, 1.0).is_err());
}

#[test]
fn depth_of_a_wall_is_its_distance_and_of_a_sphere_its_surface() {
    // A wall (box face) 1.5 m ahead and a sphere in front of part of it.
    let c = Vector3::new(1.0, 0.25, 0.0);
    let posed = one_body(vec![
        (
            ShapeSpec::Box {
                half_extents: [0.1, 3.0, 3.0],
            },
            PoseSpec::at(1.6, 0.0, 0.0),
        ),
        (
            ShapeSpec::Sphere { radius: 0.2 },
            PoseSpec::at(c.x, c.y, c.z),
        ),
    ]);
    let cam = exact(64, 48);
    let pose = looking_along_x(Vector3::zeros());
    let image = cam.render(&pose, &[&posed as &dyn RayTarget], 0).unwrap();
    assert_eq!(image.valid(), 64 * 48);
    let mut on_sphere = 0;
    for (p, seen) in image.points(&pose) {
        assert_eq!(seen, 0);
        if ((p.coords - c).norm() - 0.2).abs() < 1e-9 {
            on_sphere += 1;
        } else {
            // Depth along the optical axis is exactly the wall's distance.
            assert!((p.x - 1.5).abs() < 1e-9, "{p}");
        }
        assert!(posed.distance(&p.coords).abs() < 1e-9);
    }
    assert!(on_sphere > 20, "{on_sphere} pixels on the sphere");
    // A ray through the centre meets the sphere at |c| − r, facing back along the ray.
    let dir = nalgebra::Unit::new_normalize(c);
    let (t, n) = posed.first_hit(&Vector3::zeros(), &dir, 5.0).unwrap();
    assert!((t - (c.norm() - 0.2)).abs() < 1e-12);
    assert!((n + dir.into_inner()).norm() < 1e-12);
}

#[test]
fn grazing_near_and_far_surfaces_give_invalid_pixels() {
    // A floor 0.3 m below a camera looking along it: far pixels graze it.
    let posed = one_body(vec![(
        ShapeSpec::Box {
            half_extents: [10.0, 10.0, 0.05],
        },
        PoseSpec::at(0.0, 0.0, -0.35),
    )]);
    let mut cam = exact(40, 40);
    let pose = looking_along_x(Vector3::zeros());
    let all = cam.render(&pose, &[&posed as &dyn RayTarget], 0).unwrap();
    cam.max_incidence = 80f64.to_radians();
    let steep = cam.render(&pose, &[&posed as &dyn RayTarget], 0).unwrap();
    assert!(steep.valid() < all.valid());
    // Every valid pixel of the steep camera meets the floor within 80° of its normal.
    for (p, _) in steep.points(&pose) {
        let cos = 0.3 / p.coords.norm();
        assert!(cos >= 80f64.to_radians().cos() - 1e-12);
    }
    cam.max_depth = 1.0;
    let near = cam.render(&pose, &[&posed as &dyn RayTarget], 0).unwrap();
    assert!(near.depth.iter().all(|d| *d == 0.0 || *d <= 1.0));
    assert!(
        near.seen
            .iter()
            .zip(&near.depth)
            .all(|(s, d)| (*d == 0.0) == (*s == NOTHING))
    );
    cam.min_depth = 2.0;
    assert!(cam.render(&pose, &[&posed as &dyn RayTarget], 0).is_err());
    let nan = Isometry3::translation(f64::NAN, 0.0, 0.0);
    assert!(
        exact(4, 4)
            .render(&nan, &[&posed as &dyn RayTarget], 0)
            .is_err()
    );
}

fn wall_at(distance: f64) -> PosedScene {
    one_body(vec![(
        ShapeSpec::Box {
            half_extents: [0.01, 5.0, 5.0],
        },
        PoseSpec::at(distance + 0.01, 0.0, 0.0),
    )])
}

#[test]
fn noise_grows_with_the_square_of_depth_with_its_dropout_and_unit() {
    let noisy = |seed| DepthCamera {
        noise: Some(DepthNoise::d435(seed)),
        ..exact(100, 100)
    };
    // Looking straight at the wall, so every pixel's noise has the wall's depth.
    let pose = looking_along_x(Vector3::zeros());
    for (z, sigma) in [(0.5f64, 0.0025f64 * 0.25), (1.0, 0.0025)] {
        let wall = wall_at(z);
        let image = noisy(7)
            .render(&pose, &[&wall as &dyn RayTarget], 3)
            .unwrap();
        let depths: Vec<f64> = image.depth.iter().copied().filter(|d| *d > 0.0).collect();
        let n = depths.len() as f64;
        let mean = depths.iter().sum::<f64>() / n;
        let sd = (depths.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n).sqrt();
        // Quantisation (0.1 mm) adds its own variance, q²/12.
        let expect = (sigma * sigma + 1e-8 / 12.0).sqrt();
        assert!(
            (sd / expect - 1.0).abs() < 0.05,
            "at {z} m: sd {sd}, expected {expect}"
        );
        assert!((mean - z).abs() < 4.0 * expect / n.sqrt() + 1e-5);
        let dropped = 1.0 - n / 10_000.0;
        assert!((dropped - 0.01).abs() < 0.005, "dropout {dropped}");
        for d in depths {
            let units = d / 1e-4;
            assert!((units - units.round()).abs() < 1e-6);
        }
    }
    // The same seed and frame give the same image; another frame does not.
    let wall = wall_at(1.0);
    let a = noisy(1)
        .render(&pose, &[&wall as &dyn RayTarget], 0)
        .unwrap();
    let again = noisy(1)
        .render(&pose, &[&wall as &dyn RayTarget], 0)
        .unwrap();
    assert_eq!(a, again);
    let next = noisy(1)
        .render(&pose, &[&wall as &dyn RayTarget], 1)
        .unwrap();
    assert_ne!(a, next);
}

#[test]
fn frames_are_identical_on_one_and_two_threads() {
    let posed = Scene::from_spec(kitchen::kitchen())
        .unwrap()
        .posed(&SceneState::from([("door".to_string(), kitchen::DOOR_MAX)]))
        .unwrap();
    let cam = DepthCamera {
        intrinsics: Intrinsics::d435().decimated(4).unwrap(),
        ..DepthCamera::d435(5)
    };
    // From above the base, looking ahead and down at the open dishwasher.
    let pose =
        looking_along_x(Vector3::new(0.0, -0.45, 0.6)) * Isometry3::rotation(Vector3::x() * -0.6);
    let on = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| cam.render(&pose, &[&posed as &dyn RayTarget], 2).unwrap())
    };
    let one = on(1);
    assert!(one.valid() > 1000, "{} valid pixels", one.valid());
    assert_eq!(one, on(2));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    /// At most one point per voxel, each a point that was offered, whatever the order.
    #[test]
    fn the_map_keeps_one_offered_point_per_voxel_whatever_the_order(
        seed in 0u64..10_000,
        n in 1usize..400,
    ) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut points: Vec<Point3<f64>> = (0..n)
            .map(|_| Point3::new(
                rng.random_range(-0.1..0.1),
                rng.random_range(-0.1..0.1),
                rng.random_range(-0.1..0.1),
            ))
            .collect();
        let mut a = CloudMap::new(VOXEL).unwrap();
        let counts = a.merge(points.clone(), |_| true);
        prop_assert_eq!(counts.new_cells, a.len());
        let kept = a.points();
        let mut cells: Vec<[i64; 3]> = kept.iter().map(|p| a.cell(p)).collect();
        cells.dedup();
        prop_assert_eq!(cells.len(), kept.len());
        prop_assert!(kept.iter().all(|p| points.contains(p)));
        // Every offered point's voxel is in the map.
        prop_assert!(points.iter().all(|p| cells.contains(&a.cell(p))));
        // Shuffled and merged in two halves: the same map.
        points.shuffle(&mut rng);
        let mut b = CloudMap::new(VOXEL).unwrap();
        let half = points.len() / 2;
        b.merge(points[..half].to_vec(), |_| true);
        b.merge(points[half..].to_vec(), |_| true);
        prop_assert_eq!(a, b);
    }

    /// The map's order: 8-voxel bricks in lexicographic order, then the voxels of a brick in
    /// Morton order (compared here by the most significant bit in which two voxels' offsets
    /// in their brick differ, x before y before z at a tie of bits), across negative cells.
    #[test]
    fn the_map_orders_its_voxels_by_brick_then_morton(seed in 0u64..10_000, n in 2usize..300) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let points: Vec<Point3<f64>> = (0..n)
            .map(|_| Point3::from(Vector3::from_fn(|_, _| rng.random_range(-0.3..0.3))))
            .collect();
        let mut map = CloudMap::new(VOXEL).unwrap();
        map.merge(points, |_| true);
        let cells: Vec<[i64; 3]> = map.points().iter().map(|p| map.cell(p)).collect();
        let before = |a: &[i64; 3], b: &[i64; 3]| {
            let (ba, bb) = (a.map(|v| v.div_euclid(8)), b.map(|v| v.div_euclid(8)));
            if ba != bb {
                return ba < bb;
            }
            let (oa, ob) = (a.map(|v| v.rem_euclid(8)), b.map(|v| v.rem_euclid(8)));
            // The axis whose differing bit is highest decides (x first at a tie).
            let mut decide: Option<(u32, usize)> = None;
            for k in 0..3 {
                let x = oa[k] ^ ob[k];
                if x != 0 {
                    let msb = 63 - x.leading_zeros();
                    if decide.is_none_or(|(m, _)| msb > m) {
                        decide = Some((msb, k));
                    }
                }
            }
            decide.is_some_and(|(_, k)| oa[k] < ob[k])
        };
        for w in cells.windows(2) {
            prop_assert!(w[0] != w[1] && before(&w[0], &w[1]), "{:?}", w);
        }
    }

    /// The tree's nearest point is the nearest by brute force.
    #[test]
    fn the_tree_finds_the_nearest_point(seed in 0u64..10_000) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut draw = |s: f64| Point3::new(
            rng.random_range(-s..s),
            rng.random_range(-s..s),
            rng.random_range(-s..s),
        );
        let points: Vec<Point3<f64>> = (0..200).map(|_| draw(1.0)).collect();
        let tree = NearestPoints::new(points.clone()).unwrap();
        for _ in 0..20 {
            let x = draw(1.5);
            let brute = points.iter().map(|p| (p - x).norm()).fold(f64::INFINITY, f64::min);
            let (p, d) = tree.nearest(&x);
            prop_assert!((d - brute).abs() < 1e-12 && ((p - x).norm() - brute).abs() < 1e-12);
        }
    }
}

#[test]
fn runs_of_the_map_s_points_lie_close_together() {
    // A wall of 60 × 40 voxels (1.2 × 0.8 m) and a floor under it: runs of 16 consecutive
    // points span a few centimetres in the map's order, against tens of centimetres in the
    // voxels' lexicographic order (a column or a row of voxels at a time).
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut jitter = || rng.random_range(0.0..0.02);
    let mut points = Vec::new();
    for i in 0..60 {
        for j in 0..40 {
            points.push(Point3::new(
                0.5 + jitter(),
                0.02 * i as f64 + jitter(),
                0.02 * j as f64 + jitter(),
            ));
            points.push(Point3::new(
                0.02 * j as f64 + jitter(),
                0.02 * i as f64 + jitter(),
                jitter(),
            ));
        }
    }
    let mut map = CloudMap::new(VOXEL).unwrap();
    map.merge(points, |_| true);
    let median_radius = |points: &[Point3<f64>]| {
        let mut r: Vec<f64> = points
            .chunks(16)
            .map(|run| {
                let lo = run
                    .iter()
                    .fold(Vector3::repeat(f64::INFINITY), |m, p| m.inf(&p.coords));
                let hi = run
                    .iter()
                    .fold(Vector3::repeat(f64::NEG_INFINITY), |m, p| m.sup(&p.coords));
                (hi - lo).norm() / 2.0
            })
            .collect();
        r.sort_by(f64::total_cmp);
        r[r.len() / 2]
    };
    let ours = map.points();
    let mut lexicographic = ours.clone();
    lexicographic.sort_by_key(|p| map.cell(p));
    let (a, b) = (median_radius(&ours), median_radius(&lexicographic));
    assert!(a < 0.06 && 2.5 * a < b, "{a} m against {b} m");
}

#[test]
fn the_map_filters_drops_non_finite_points_and_clears() {
    let mut map = CloudMap::new(VOXEL).unwrap();
    let points = vec![
        Point3::new(0.001, 0.001, 0.001),
        Point3::new(0.5, 0.0, 0.0),
        Point3::new(f64::NAN, 0.0, 0.0),
        Point3::new(0.012, 0.009, 0.011),
    ];
    let c = map.merge(points, |p| p.x < 0.4);
    assert_eq!(
        (c.offered, c.filtered, c.non_finite, c.new_cells),
        (4, 1, 1, 1)
    );
    // Of the two points in voxel (0, 0, 0), the one nearer its centre (1, 1, 1) cm stays.
    assert_eq!(map.points(), vec![Point3::new(0.012, 0.009, 0.011)]);
    map.merge(
        [Point3::new(0.5, 0.0, 0.0), Point3::new(0.9, 0.0, 0.0)],
        |_| true,
    );
    // Forgetting drops exactly the points asked for and counts them.
    assert_eq!(map.forget(|p| p.x > 0.8), 1);
    assert_eq!(map.forget(|p| p.x > 0.8), 0);
    assert_eq!(
        map.points(),
        vec![Point3::new(0.012, 0.009, 0.011), Point3::new(0.5, 0.0, 0.0)]
    );
    map.clear();
    assert!(map.is_empty() && map.tree().is_none());
    assert!(CloudMap::new(0.0).is_none() && CloudMap::new(f64::NAN).is_none());
    assert!(NearestPoints::new(vec![Point3::new(f64::INFINITY, 0.0, 0.0)]).is_none());
}

#[test]
fn parts_as_parry_shapes_have_the_parts_distances() {
    // Every part of the open kitchen: parry's projection onto its shape and pose against the
    // part's own signed distance.
    let posed = Scene::from_spec(kitchen::kitchen())
        .unwrap()
        .posed(&SceneState::from([("door".to_string(), 0.7)]))
        .unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    for (part, (pose, shape)) in posed.parts().iter().zip(posed.parry_shapes()) {
        for _ in 0..20 {
            let c = part.world_from_part.translation.vector;
            let x = c + Vector3::new(
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.3..0.3),
            );
            let q = PVec::new(x.x, x.y, x.z);
            let proj = shape.project_point(&pose, q, false);
            let d = (proj.point - q).length();
            let parry = if proj.is_inside { -d } else { d };
            let (ours, _, _) = part.distance_gradient_hessian(&x);
            assert!(
                (parry - ours).abs() < 1e-9,
                "{part:?} at {x}: parry {parry}, ours {ours}"
            );
        }
    }
}

#[test]
fn frames_cast_by_tiles_are_the_frames_of_every_ray_through_the_hierarchy() {
    let posed = Scene::from_spec(kitchen::kitchen())
        .unwrap()
        .posed(&SceneState::from([
            ("door".to_string(), kitchen::DOOR_MAX),
            ("lower-rack".to_string(), kitchen::RACK_TRAVEL),
        ]))
        .unwrap();
    // The same scene as one piece without a box: every ray goes through the hierarchy.
    let whole =
        |o: &Vector3<f64>, d: &nalgebra::Unit<Vector3<f64>>, max: f64| posed.first_hit(o, d, max);
    let cam = DepthCamera {
        intrinsics: Intrinsics::d435().decimated(4).unwrap(),
        ..DepthCamera::d435(9)
    };
    // Above the base looking at the dishwasher; over the rack looking down; low, looking
    // along the floor (boxes reaching behind the camera); from inside the tub.
    let views = [
        looking_along_x(Vector3::new(0.0, -0.45, 0.6)) * Isometry3::rotation(Vector3::x() * -0.6),
        looking_along_x(Vector3::new(0.3, -0.45, 0.5)) * Isometry3::rotation(Vector3::x() * -1.4),
        looking_along_x(Vector3::new(-0.3, -0.3, kitchen::FLOOR_Z + 0.05)),
        looking_along_x(Vector3::new(0.75, -0.45, 0.3)) * Isometry3::rotation(Vector3::y() * 2.5),
    ];
    let mut seen = 0;
    for pose in views {
        let tiles = cam.render(&pose, &[&posed as &dyn RayTarget], 4).unwrap();
        let rays = cam.render(&pose, &[&whole as &dyn RayTarget], 4).unwrap();
        assert_eq!(tiles, rays);
        seen += tiles.valid();
    }
    assert!(seen > 40_000, "{seen} valid pixels");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    /// Points arriving in runs within one voxel (as a frame's neighbouring pixels do) make the
    /// same map, and count the same new voxels, as the same points merged one at a time.
    #[test]
    fn runs_of_points_in_one_voxel_merge_as_the_points_one_by_one(
        seed in 0u64..10_000,
        n in 1usize..400,
    ) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut points: Vec<Point3<f64>> = (0..n)
            .map(|_| Point3::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
            ))
            .collect();
        // Grouped by voxel, each run in a random order; a few points repeated.
        let grid = CloudMap::new(VOXEL).unwrap();
        points.shuffle(&mut rng);
        points.sort_by_key(|p| grid.cell(p));
        let repeats: Vec<Point3<f64>> = points.iter().step_by(7).copied().collect();
        points.extend(repeats);
        let mut at_once = CloudMap::new(VOXEL).unwrap();
        let counts = at_once.merge(points.clone(), |_| true);
        let mut one_by_one = CloudMap::new(VOXEL).unwrap();
        let mut new_cells = 0;
        for p in &points {
            new_cells += one_by_one.merge([*p], |_| true).new_cells;
        }
        prop_assert_eq!(counts.new_cells, new_cells);
        prop_assert_eq!(counts.offered, points.len());
        prop_assert_eq!(at_once, one_by_one);
    }
}
