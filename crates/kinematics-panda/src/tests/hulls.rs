//! Ground truth: the hulls against the meshes, distances against independent computations,
//! rays, held objects.

use super::*;
use crate::{Held, Obstacles, Piece, RobotHulls, RobotMeshes, parry_pose};
use parry3d_f64::math::Vector as PVec;
use parry3d_f64::shape::SharedShape;
use rand::{Rng, SeedableRng};

fn robot() -> (Panda, RobotMeshes, RobotHulls) {
    let p = Panda::new();
    let meshes = RobotMeshes::new(&p).unwrap();
    let hulls = RobotHulls::new(&meshes).unwrap();
    (p, meshes, hulls)
}

fn ready() -> Vector<ARM_JOINTS> {
    Vector::<ARM_JOINTS>::from_column_slice(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
}

#[test]
fn the_hulls_hold_the_meshes_and_differ_from_them_by_about_a_millimetre() {
    let (_, meshes, hulls) = robot();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut worst: f64 = 0.0;
    for (mesh, (link, hull)) in meshes.links().iter().zip(hulls.links()) {
        assert_eq!(mesh.link, *link);
        let (hv, hi) = hull.to_trimesh();
        // Every mesh vertex is in the hull (on it or inside).
        for t in mesh.triangles() {
            for v in t {
                let q = PVec::new(v.x, v.y, v.z);
                let proj = hull.project_local_point(q, true);
                assert!(proj.is_inside || (proj.point - q).length() < 1e-9);
            }
        }
        // Points on the hull's faces are at most a little outside the mesh.
        for tri in &hi {
            for _ in 0..20 {
                let (a, b): (f64, f64) = (rng.random(), rng.random());
                let (a, b) = if a + b > 1.0 {
                    (1.0 - a, 1.0 - b)
                } else {
                    (a, b)
                };
                let [p0, p1, p2] = tri.map(|i| hv[i as usize]);
                let x = p0 + (p1 - p0) * a + (p2 - p0) * b;
                let d = mesh.signed_distance_local(&Point3::new(x.x, x.y, x.z));
                // (The mesh's own inside test is good to about a micrometre.)
                assert!(d > -1e-5, "a point of the hull is inside the mesh by {d}");
                worst = worst.max(d);
            }
        }
    }
    println!(
        "largest gap between a link's hull and its mesh: {:.2} mm",
        worst * 1e3
    );
    assert!(worst < 0.001, "hull and mesh differ by {worst} m");
}

use parry3d_f64::query::PointQuery;

fn ball_at(c: &Point3<f64>, r: f64) -> Obstacles {
    let pose = parry_pose(&nalgebra::Isometry3::translation(c.x, c.y, c.z));
    Obstacles::new([(pose, SharedShape::ball(r))]).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// For a convex piece and a ball, the signed distance is the centre's signed distance minus
    /// the radius (that of the Minkowski sum): GJK and EPA against parry's point projection.
    #[test]
    fn distance_to_a_ball_is_the_centres_distance_minus_the_radius(
        q in super::within_limits(),
        dx in -0.4..0.4f64, dy in -0.4..0.4f64, dz in 0.0..0.9f64, r in 0.01..0.2f64,
    ) {
        let (p, _, hulls) = robot();
        let poses = p.forward_kinematics(&q);
        let robot = hulls.posed(&poses);
        let c = Point3::new(dx + 0.3, dy, dz);
        let (dc, _) = robot.point_distance(&c);
        let got = robot.clearance(&ball_at(&c, r), |_, _| false).unwrap();
        prop_assert!((got.distance - (dc - r)).abs() < 1e-6, "{} vs {}", got.distance, dc - r);
    }

    /// The pruned search over pairs equals trying every pair.
    #[test]
    fn the_pruned_clearance_equals_every_pair(q in super::within_limits(), seed in 0u64..1000) {
        let (p, _, hulls) = robot();
        let poses = p.forward_kinematics(&q);
        let robot = hulls.posed(&poses);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let items: Vec<_> = (0..12).map(|_| {
            let t = nalgebra::Isometry3::new(
                Vector3::new(rng.random_range(-0.8..0.8), rng.random_range(-0.8..0.8), rng.random_range(-0.2..1.0)),
                Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)),
            );
            (parry_pose(&t), SharedShape::cuboid(rng.random_range(0.01..0.2), rng.random_range(0.01..0.2), rng.random_range(0.01..0.2)))
        }).collect();
        let all = Obstacles::new(items.clone()).unwrap();
        let got = robot.clearance(&all, |_, _| false).unwrap();
        let mut best = f64::INFINITY;
        for (k, item) in items.into_iter().enumerate() {
            let one = Obstacles::new([item]).unwrap();
            // One obstacle at a time, skipping all pieces but one at a time.
            for (piece, _) in robot.boxes() {
                if let Some(c) = robot.clearance(&one, |other, _| other != piece) {
                    best = best.min(c.distance);
                    if c.distance == got.distance {
                        prop_assert_eq!((c.piece, k), (got.piece, got.obstacle));
                    }
                }
            }
        }
        prop_assert_eq!(got.distance, best);
    }

    /// The inside test is the sign of the distance, for points around every piece (many of
    /// them inside one) and a few far away.
    #[test]
    fn inside_is_the_sign_of_the_distance(q in super::within_limits(), seed in 0u64..1000) {
        let (p, _, hulls) = robot();
        let poses = p.forward_kinematics(&q);
        let robot = hulls.posed(&poses);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut inside = 0;
        for i in 0..robot.len() {
            let (_, lo, hi) = robot.piece(i);
            for _ in 0..25 {
                let x = Point3::from(Vector3::from_fn(|k, _| {
                    rng.random_range(lo[k] - 0.02..hi[k] + 0.02)
                }));
                let expect = robot.point_distance(&x).0 < 0.0;
                prop_assert_eq!(robot.contains(&x), expect, "{}", x);
                inside += usize::from(expect);
            }
        }
        prop_assert!(inside > 0);
        prop_assert!(!robot.contains(&Point3::new(3.0, 0.0, 0.5)));
    }
}

#[test]
fn rays_hit_the_nearest_piece_on_its_surface() {
    let (p, _, hulls) = robot();
    let robot = hulls.posed(&p.forward_kinematics(&ready()));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let mut hits = 0;
    for _ in 0..300 {
        let origin = Vector3::new(1.2, rng.random_range(-0.6..0.6), rng.random_range(0.0..1.0));
        let target = Vector3::new(
            rng.random_range(-0.1..0.5),
            rng.random_range(-0.2..0.2),
            rng.random_range(0.0..1.0),
        );
        let dir = nalgebra::Unit::new_normalize(target - origin);
        let Some((t, n, _)) = robot.cast_ray(&origin, &dir, 3.0) else {
            continue;
        };
        hits += 1;
        let x = Point3::from(origin + dir.into_inner() * t);
        // On a surface, facing the ray, and nothing nearer along it.
        assert!(robot.point_distance(&x).0.abs() < 1e-9);
        assert!((n.norm() - 1.0).abs() < 1e-9 && n.dot(&dir) < 0.0);
        for s in [0.25, 0.5, 0.75, 0.99] {
            assert!(
                robot
                    .point_distance(&Point3::from(origin + dir.into_inner() * (t * s)))
                    .0
                    > 0.0
            );
        }
    }
    assert!(hits > 50, "only {hits} rays hit the robot");
}

#[test]
fn a_held_plate_is_part_of_the_robot_and_a_bad_one_is_refused() {
    let (p, _, mut hulls) = robot();
    let hand = p.link("panda_hand").unwrap();
    let q = ready();
    let poses = p.forward_kinematics(&q);
    // A plate of radius 11 cm held 10 cm in front of the hand, its axis along the hand's x.
    let link_from_object = nalgebra::Isometry3::new(
        Vector3::new(0.0, 0.0, 0.10),
        Vector3::y() * std::f64::consts::FRAC_PI_2,
    );
    // parry's cylinders stand along y: turn it so the axis is the object's z.
    let turn = nalgebra::Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
    hulls
        .hold(Held {
            name: "plate".into(),
            link: hand,
            link_from_object: link_from_object * turn,
            shape: SharedShape::cylinder(0.005, 0.11),
        })
        .unwrap();
    let robot = hulls.posed(&poses);
    // 3 cm beyond the rim, in the plate's plane: the plate is the nearest piece.
    let world_from_plate = poses.get(hand) * link_from_object;
    let x = world_from_plate * Point3::new(0.0, 0.14, 0.0);
    let (d, piece) = robot.point_distance(&x);
    assert_eq!(piece, Piece::Held(0));
    assert!((d - 0.03).abs() < 1e-9, "{d}");
    assert!(
        (robot
            .clearance(&ball_at(&x, 0.01), |_, _| false)
            .unwrap()
            .distance
            - 0.02)
            .abs()
            < 1e-6
    );
    // Non-convex objects and non-finite poses are refused.
    let mut bad = hulls.clone();
    let nan = nalgebra::Isometry3::translation(f64::NAN, 0.0, 0.0);
    assert!(
        bad.hold(Held {
            name: "nan".into(),
            link: hand,
            link_from_object: nan,
            shape: SharedShape::ball(0.1)
        })
        .is_err()
    );
    let concave = SharedShape::compound(vec![
        (
            parry_pose(&nalgebra::Isometry3::translation(0.1, 0.0, 0.0)),
            SharedShape::ball(0.01),
        ),
        (
            parry_pose(&nalgebra::Isometry3::translation(-0.1, 0.0, 0.0)),
            SharedShape::ball(0.01),
        ),
    ]);
    assert!(
        bad.hold(Held {
            name: "two balls".into(),
            link: hand,
            link_from_object,
            shape: concave.clone()
        })
        .is_err()
    );
    // So are non-convex obstacles.
    let at = parry_pose(&nalgebra::Isometry3::identity());
    assert!(Obstacles::new([(at, concave)]).is_err());
    bad.release();
    assert!(bad.held().is_empty());
}

#[test]
fn one_piece_placed_alone_is_the_piece_of_the_placed_robot() {
    let (panda, _, mut hulls) = robot();
    hulls
        .hold(crate::Held {
            name: "ball".into(),
            link: panda.link("panda_hand").unwrap(),
            link_from_object: crate::Pose::translation(0.0, 0.0, 0.15),
            shape: parry3d_f64::shape::SharedShape::ball(0.04),
        })
        .unwrap();
    let poses = panda.forward_kinematics(&ready());
    let placed = hulls.posed(&poses);
    for i in 0..placed.len() {
        assert_eq!(hulls.piece_pose(i, &poses), *placed.piece_pose(i));
        for x in [Point3::new(0.4, 0.1, 0.5), Point3::new(0.0, 0.0, 0.3)] {
            let alone = hulls.piece_point_distance(i, &hulls.piece_pose(i, &poses), &x);
            assert_eq!(alone, placed.piece_point_distance(i, &x));
        }
    }
}

#[test]
fn the_held_plate_hangs_from_the_fingers_by_its_rim() {
    let (panda, _, mut hulls) = robot();
    hulls.hold(crate::held_plate(&panda).unwrap()).unwrap();
    let poses = panda.forward_kinematics(&ready());
    let placed = hulls.posed(&poses);
    let tcp_pose = poses.get(panda.link("panda_hand_tcp").unwrap());
    let (approach, across) = (
        tcp_pose.rotation * nalgebra::Vector3::z(),
        tcp_pose.rotation * nalgebra::Vector3::y(),
    );
    let plate = placed.len() - 1;
    // 1 mm off the plate's middle plane (exactly on it, parry's cylinder projects an inside
    // point onto its side even when a face is nearer): at the TCP, 1 cm inside the rim, the
    // nearest face is 4 mm away; at the centre too.
    let tcp = Point3::from(tcp_pose.translation.vector) + across * 0.001;
    let (d, _) = placed.piece_point_distance(plate, &tcp);
    assert!((d + crate::PLATE[1] - 0.001).abs() < 1e-9, "{d}");
    let centre = tcp + approach * (crate::PLATE[0] - 0.01);
    let (d, _) = placed.piece_point_distance(plate, &centre);
    assert!((d + crate::PLATE[1] - 0.001).abs() < 1e-9, "{d}");
    // The rim, a radius along the approach from the centre, is on the surface.
    let rim = centre + approach * crate::PLATE[0];
    assert!(placed.piece_point_distance(plate, &rim).0.abs() < 1e-9);
}
