//! The exact meshes: parry shapes against the STLs, signed distances, bad mesh files.

use super::*;
use crate::{LinkMesh, RobotMeshes};
use parry3d_f64::math::Vector as PVec;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::Triangle;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Crossings of the ray `p + t d` (t > 0) with the mesh (Möller–Trumbore), independent of
/// parry: odd means inside a closed mesh.
fn crossings(m: &LinkMesh, p: &Point3<f64>, d: &Vector3<f64>) -> usize {
    m.triangles()
        .filter(|[a, b, c]| {
            let (e1, e2) = (b - a, c - a);
            let h = d.cross(&e2);
            let det = e1.dot(&h);
            if det.abs() < 1e-14 {
                return false;
            }
            let s = p - a;
            let u = s.dot(&h) / det;
            let q = s.cross(&e1);
            let v = d.dot(&q) / det;
            let t = e2.dot(&q) / det;
            (0.0..=1.0).contains(&u) && v >= 0.0 && u + v <= 1.0 && t > 0.0
        })
        .count()
}

#[test]
fn every_link_mesh_is_closed_and_loaded() {
    let p = Panda::new();
    let meshes = RobotMeshes::new(&p).unwrap();
    assert_eq!(meshes.links().len(), 11);
    for m in meshes.links() {
        let n = m.triangles().count();
        assert!((32..=300).contains(&n), "{}: {n}", p.link_names()[m.link.0]);
    }
}

#[test]
fn signed_distances_agree_with_ray_parity_and_brute_force() {
    let p = Panda::new();
    let meshes = RobotMeshes::new(&p).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    // An irrational-ish direction avoids rays through edges and vertices.
    let dir = Vector3::new(0.3127, 0.8311, 0.4597).normalize();
    let (mut inside, mut outside) = (0, 0);
    for m in meshes.links() {
        let (lo, hi) = m.local_bounds();
        let tris: Vec<Triangle> = m
            .triangles()
            .map(|[a, b, c]| {
                Triangle::new(
                    PVec::new(a.x, a.y, a.z),
                    PVec::new(b.x, b.y, b.z),
                    PVec::new(c.x, c.y, c.z),
                )
            })
            .collect();
        for _ in 0..150 {
            let x = Point3::new(
                rng.random_range(lo.x - 0.03..hi.x + 0.03),
                rng.random_range(lo.y - 0.03..hi.y + 0.03),
                rng.random_range(lo.z - 0.03..hi.z + 0.03),
            );
            let d = m.signed_distance_local(&x);
            let q = PVec::new(x.x, x.y, x.z);
            let brute = tris
                .iter()
                .map(|t| t.distance_to_local_point(q, false))
                .fold(f64::INFINITY, f64::min);
            assert!((d.abs() - brute).abs() < 1e-12, "|{d}| vs {brute}");
            if d.abs() > 1e-4 {
                let odd = crossings(m, &x, &dir) % 2 == 1;
                assert_eq!(d < 0.0, odd, "link {:?} at {x}: d = {d}", m.link);
                if odd {
                    inside += 1;
                } else {
                    outside += 1;
                }
            }
        }
    }
    // The sample exercises both signs.
    assert!(
        inside > 150 && outside > 300,
        "{inside} inside, {outside} outside"
    );
}

#[test]
fn the_whole_robot_distance_is_the_closest_link() {
    let p = Panda::new();
    let meshes = RobotMeshes::new(&p).unwrap();
    let q = p
        .config(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
        .unwrap();
    let poses = p.forward_kinematics(&q);
    // High above the robot: distance ≈ height above the top of the arm.
    let (d, _) = meshes.distance(&poses, &Point3::new(0.0, 0.0, 3.0));
    assert!(d > 1.8 && d < 2.9, "{d}");
    // Near the TCP (between the fingers' tips) the closest link is a finger or the hand.
    // 3 cm beyond the TCP along its approach axis.
    let ahead = poses.get(p.link("panda_hand_tcp").unwrap()) * Point3::new(0.0, 0.0, 0.03);
    let (d, link) = meshes.distance(&poses, &ahead);
    let name = &p.link_names()[link.0];
    assert!(d > 0.0 && d < 0.1, "{d}");
    assert!(name.contains("finger") || name == "panda_hand", "{name}");
    for x in [Point3::new(0.3, 0.2, 0.4), Point3::new(-0.1, 0.0, 0.2)] {
        let (d, link) = meshes.distance(&poses, &x);
        let per_link: Vec<f64> = meshes
            .links()
            .iter()
            .map(|m| meshes.link_distance(&poses, m, &x))
            .collect();
        let min = per_link.iter().copied().fold(f64::INFINITY, f64::min);
        assert_eq!(d, min);
        assert_eq!(
            meshes.link_distance(
                &poses,
                meshes.links().iter().find(|m| m.link == link).unwrap(),
                &x
            ),
            d
        );
    }
}

#[test]
fn broken_meshes_are_errors() {
    let p = Panda::new();
    let mut files: Vec<(&str, &[u8])> = crate::COLLISION_STL.to_vec();
    files.retain(|(n, _)| *n != "link3.stl");
    assert!(matches!(
        RobotMeshes::from_stl(&p, &files),
        Err(PandaError::Mesh(_))
    ));
    let garbage: &[u8] = b"solid nothing\nendsolid";
    let mut files: Vec<(&str, &[u8])> = crate::COLLISION_STL.to_vec();
    files[3] = ("link3.stl", garbage);
    assert!(RobotMeshes::from_stl(&p, &files).is_err());
}
