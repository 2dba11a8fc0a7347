//! Every primitive field answers every finite point: a finite value, gradient and Hessian from
//! the subnormals to 1e300 (placed shapes: rotating a point near `f64::MAX` overflows), and far
//! out the value is the distance from the shape. The cylinder and the unplaced shapes are
//! checked up to `f64::MAX` itself, where the value saturates.

use fields::{
    Arc, Capsule, Circle, Cuboid, Cylinder, DistanceFieldHessian, Placed2, Rectangle, Shape2,
    Sphere, Triangle,
};
use nalgebra::{Vector2, Vector3};
use proptest::prelude::*;

#[path = "../src/testing.rs"]
mod testing;
use testing::any_finite;

fn shapes() -> Vec<(&'static str, Shape2)> {
    vec![
        (
            "circle",
            Shape2::Circle(Circle::new(Vector2::new(0.3, -0.2), 0.5).unwrap()),
        ),
        (
            "box",
            Shape2::Rectangle(Placed2::new(
                Rectangle::new(Vector2::new(0.1, 0.2), Vector2::new(0.5, 0.3)).unwrap(),
                Vector2::zeros(),
                0.4,
            )),
        ),
        (
            "triangle",
            Shape2::Triangle(
                Triangle::new(
                    Vector2::new(-0.5, -0.4),
                    Vector2::new(0.6, -0.3),
                    Vector2::new(0.0, 0.5),
                )
                .unwrap(),
            ),
        ),
        (
            "arc",
            Shape2::Arc(Arc::new(Vector2::new(0.0, 0.1), 0.45, 0.08, 1.2, 1.9).unwrap()),
        ),
    ]
}

/// The same, up to 1e300 in magnitude.
fn up_to_1e300() -> impl Strategy<Value = f64> {
    any_finite().prop_map(|v| v.clamp(-1e300, 1e300))
}

fn finite<const D: usize>(
    v: f64,
    g: &nalgebra::SVector<f64, D>,
    h: &nalgebra::SMatrix<f64, D, D>,
) -> bool {
    v.is_finite() && g.iter().all(|c| c.is_finite()) && h.iter().all(|c| c.is_finite())
}

/// `‖p‖` without overflow.
fn length<const D: usize>(p: &nalgebra::SVector<f64, D>) -> f64 {
    let m = p.amax();
    if m == 0.0 { 0.0 } else { m * (p / m).norm() }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn every_finite_point_has_a_finite_answer(
        x in any_finite(), y in any_finite(), z in any_finite(), angle in -3.0..3.0f64,
        u in up_to_1e300(), w in up_to_1e300(),
    ) {
        for (name, s) in shapes() {
            let placed = Placed2::new(s, Vector2::new(2.0, -1.0), angle);
            let (p, q) = (Vector2::new(x, y), Vector2::new(u, w));
            // The box is itself a rotated rectangle: up to 1e300 like every placed shape.
            let whole = if name == "box" { q } else { p };
            for (label, at, (v, g, h)) in [
                ("plain", whole, s.distance_gradient_hessian(&whole)),
                ("plain", q, s.distance_gradient_hessian(&q)),
                ("placed", q, placed.distance_gradient_hessian(&q)),
            ] {
                let (p, far) = (at, at.amax());
                prop_assert!(finite(v, &g, &h), "{name} {label} at {p:?}: {v} {g:?} {h:?}");
                if far > 1e6 {
                    let expect = length(&p).min(f64::MAX);
                    prop_assert!(
                        (v - expect).abs() <= 5.0 + 1e-9 * far,
                        "{name} {label} at {p:?}: {v}, expected about {expect}"
                    );
                    prop_assert!((g.norm() - 1.0).abs() < 1e-6, "{name} {label} at {p:?}: {g:?}");
                }
            }
        }
        let q = Vector3::new(x, y, z);
        let solids: [(&str, &dyn DistanceFieldHessian<3>); 4] = [
            ("cylinder", &Cylinder::new(0.3, 0.5).unwrap()),
            ("sphere", &Sphere::new(0.3).unwrap()),
            ("box", &Cuboid::new(Vector3::new(0.3, 0.2, 0.1)).unwrap()),
            ("capsule", &Capsule::new(0.05, 0.2).unwrap()),
        ];
        for (name, solid) in solids {
            let (v, g, h) = solid.distance_gradient_hessian(&q);
            prop_assert!(finite(v, &g, &h), "{name} at {q:?}: {v} {g:?} {h:?}");
            prop_assert!((g.norm() - 1.0).abs() < 1e-9, "{name} at {q:?}: {g:?}");
        }
    }
}
