//! The sphere, the box and the capsule against parry3d's exact point projections, finite
//! differences of their own values, and the eikonal property.

use fields::{Capsule, Cuboid, DistanceField, DistanceFieldHessian, Sphere, fd};
use nalgebra::{Matrix3, Vector3};
use parry3d_f64::math::Vector as PVec;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape;
use proptest::prelude::*;

/// parry's signed distance: the distance to the projection on the boundary, negative inside.
fn parry_signed(shape: &dyn PointQuery, p: &Vector3<f64>) -> f64 {
    let point = PVec::new(p.x, p.y, p.z);
    let proj = shape.project_local_point(point, false);
    let d = (proj.point - point).length();
    if proj.is_inside { -d } else { d }
}

fn shapes() -> (Sphere, Cuboid, Capsule) {
    (
        Sphere::new(0.3).unwrap(),
        Cuboid::new(Vector3::new(0.3, 0.2, 0.1)).unwrap(),
        Capsule::new(0.05, 0.2).unwrap(),
    )
}

#[test]
fn values_at_known_points() {
    let (sphere, cuboid, capsule) = shapes();
    let cases: [(&dyn DistanceField<3>, Vector3<f64>, f64); 9] = [
        (&sphere, Vector3::new(0.0, 0.0, 0.5), 0.2),
        (&sphere, Vector3::zeros(), -0.3),
        // A face, an edge and a corner of the box, and inside nearest the z faces.
        (&cuboid, Vector3::new(0.5, 0.0, 0.0), 0.2),
        (&cuboid, Vector3::new(0.6, 0.6, 0.0), 0.5),
        (&cuboid, Vector3::new(-0.4, 0.3, -0.3), 0.06f64.sqrt()),
        (&cuboid, Vector3::new(0.1, -0.05, 0.02), -0.08),
        // Beside the capsule's segment, beyond its end, on its axis.
        (&capsule, Vector3::new(0.0, 0.3, 0.1), 0.25),
        (&capsule, Vector3::new(0.0, 0.0, -0.5), 0.25),
        (&capsule, Vector3::new(0.0, 0.0, 0.1), -0.05),
    ];
    for (i, (f, p, d)) in cases.into_iter().enumerate() {
        assert!(
            (f.distance(&p) - d).abs() < 1e-12,
            "case {i}: {} vs {d}",
            f.distance(&p)
        );
    }
    assert!(Sphere::new(0.0).is_err() && Sphere::new(f64::INFINITY).is_err());
    assert!(Cuboid::new(Vector3::new(1.0, -1.0, 1.0)).is_err());
    assert!(Capsule::new(0.1, f64::NAN).is_err() && Capsule::new(-0.1, 1.0).is_err());
}

proptest! {
    #[test]
    fn every_solid_agrees_with_parry(
        x in -0.6..0.6f64, y in -0.6..0.6f64, z in -0.6..0.6f64,
    ) {
        let p = Vector3::new(x, y, z);
        let (sphere, cuboid, capsule) = shapes();
        let cases: [(&dyn DistanceField<3>, f64); 3] = [
            (&sphere, parry_signed(&shape::Ball::new(0.3), &p)),
            (&cuboid, parry_signed(&shape::Cuboid::new(PVec::new(0.3, 0.2, 0.1)), &p)),
            (&capsule, parry_signed(&shape::Capsule::new_z(0.2, 0.05), &p)),
        ];
        for (f, truth) in cases {
            prop_assert!((f.distance(&p) - truth).abs() < 1e-12, "{p}: {} vs {truth}", f.distance(&p));
        }
    }

    #[test]
    fn gradients_are_unit_and_match_finite_differences_with_the_hessians(
        x in -0.6..0.6f64, y in -0.6..0.6f64, z in -0.6..0.6f64,
    ) {
        let p = Vector3::new(x, y, z);
        let (sphere, cuboid, capsule) = shapes();
        // Off the sets where a field is only C¹ (or C⁰): the box's inner medial planes and
        // the boundaries between its face, edge and corner regions, the capsule's end planes.
        let q = p.abs() - Vector3::new(0.3, 0.2, 0.1);
        let inside = q.iter().all(|v| *v < 0.0);
        let mut sorted = [q.x, q.y, q.z];
        sorted.sort_by(f64::total_cmp);
        let box_smooth = q.iter().all(|v| v.abs() > 1e-3)
            && (!inside || sorted[2] - sorted[1] > 1e-3);
        let capsule_smooth = (z.abs() - 0.2).abs() > 1e-3;
        let cases: [(&dyn DistanceFieldHessian<3>, bool); 3] = [
            (&sphere, p.norm() > 1e-2),
            (&cuboid, box_smooth),
            (&capsule, capsule_smooth && p.xy().norm() > 1e-2),
        ];
        for (i, (f, smooth)) in cases.into_iter().enumerate() {
            let (_, g, h) = f.distance_gradient_hessian(&p);
            prop_assert!((g.norm() - 1.0).abs() < 1e-12, "{i}: |∇| = {}", g.norm());
            prop_assert!((h - h.transpose()).norm() < 1e-12);
            if !smooth {
                continue;
            }
            let value = |q: &Vector3<f64>| f.distance_gradient_hessian(q).0;
            let g_fd = fd::gradient(value, &p, 1e-6);
            prop_assert!((g - g_fd).norm() < 1e-6, "{i} at {p}: {g} vs {g_fd}");
            let h_fd = Matrix3::from_columns(&[0, 1, 2].map(|k| {
                let mut e = Vector3::zeros();
                e[k] = 1e-6;
                (f.distance_gradient_hessian(&(p + e)).1 - f.distance_gradient_hessian(&(p - e)).1)
                    / 2e-6
            }));
            prop_assert!((h - h_fd).norm() < 1e-4 * (1.0 + h.norm()), "{i} at {p}: {h} vs {h_fd}");
        }
    }
}
