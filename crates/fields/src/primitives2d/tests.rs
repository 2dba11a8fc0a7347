//! Property tests of the primitives: analytic derivatives against finite differences, unit
//! gradients, and values against a brute-force distance to a densely sampled boundary.

use super::*;
use crate::fd;
use proptest::prelude::*;
use std::f64::consts::PI;

const H: f64 = 1e-5;

fn circle() -> Circle {
    Circle::new(Vector2::new(0.3, -0.2), 0.8).unwrap()
}
fn rectangle() -> Rectangle {
    Rectangle::new(Vector2::new(-0.2, 0.1), Vector2::new(0.9, 0.4)).unwrap()
}
fn triangle() -> Triangle {
    // Given clockwise on purpose: the constructor must reorient it.
    Triangle::new(
        Vector2::new(-1.0, -0.5),
        Vector2::new(0.2, 1.2),
        Vector2::new(1.1, -0.7),
    )
    .unwrap()
}
fn arc() -> Arc {
    Arc::new(Vector2::new(0.1, 0.2), 1.0, 0.15, 0.4, 1.2).unwrap()
}
fn placed() -> Placed2<Rectangle> {
    Placed2::new(rectangle(), Vector2::new(0.5, -0.3), 0.7)
}

fn point() -> impl Strategy<Value = Vector2<f64>> {
    (-3.0..3.0f64, -3.0..3.0f64).prop_map(|(x, y)| Vector2::new(x, y))
}

/// The stencil points of a second-order finite difference of the gradient.
fn stencil(p: &Vector2<f64>) -> [Vector2<f64>; 9] {
    let mut out = [*p; 9];
    let mut k = 0;
    for dx in [-2.0, -1.0, 0.0, 1.0, 2.0] {
        out[k] = p + Vector2::new(dx * H, 0.0);
        k += 1;
    }
    for dy in [-2.0, -1.0, 1.0, 2.0] {
        out[k] = p + Vector2::new(0.0, dy * H);
        k += 1;
    }
    out
}

fn check_derivatives<F: DistanceFieldHessian<2>>(
    f: &F,
    p: &Vector2<f64>,
) -> Result<(), TestCaseError> {
    let (d, g, h) = f.distance_gradient_hessian(p);
    prop_assert!((d - f.distance(p)).abs() < 1e-14);
    let fd_g = fd::gradient(|x| f.distance(x), p, H);
    prop_assert!((fd_g - g).norm() < 1e-6, "gradient {g} vs fd {fd_g} at {p}");
    let fd_h = fd::jacobian(|x| f.distance_and_gradient(x).1, p, H);
    let scale = 1.0 + h.norm();
    prop_assert!(
        (fd_h - h).norm() < 1e-4 * scale,
        "hessian {h} vs fd {fd_h} at {p}"
    );
    prop_assert!((h - h.transpose()).norm() < 1e-12);
    Ok(())
}

fn same_region<R: PartialEq>(p: &Vector2<f64>, region: impl Fn(&Vector2<f64>) -> R) -> bool {
    let r = region(p);
    stencil(p).iter().all(|q| region(q) == r)
}

/// Brute-force distance from `p` to points sampled along a closed polyline's edges.
fn polyline_distance(p: &Vector2<f64>, corners: &[Vector2<f64>]) -> f64 {
    let per_edge = 20_000;
    let mut best = f64::INFINITY;
    for k in 0..corners.len() {
        let (a, b) = (corners[k], corners[(k + 1) % corners.len()]);
        for i in 0..=per_edge {
            let q = a + (b - a) * (i as f64 / per_edge as f64);
            best = best.min((p - q).norm());
        }
    }
    best
}

fn rectangle_corners(r: &Rectangle) -> [Vector2<f64>; 4] {
    let (c, h) = (r.center(), r.half_extents());
    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .map(|(sx, sy)| c + Vector2::new(sx * h.x, sy * h.y))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn circle_derivatives_match_finite_differences(p in point()) {
        let c = circle();
        prop_assume!((p - c.center()).norm() > 1e-2);
        check_derivatives(&c, &p)?;
    }

    #[test]
    fn rectangle_derivatives_match_finite_differences(p in point()) {
        let r = rectangle();
        prop_assume!(same_region(&p, |q| r.region(q)));
        check_derivatives(&r, &p)?;
    }

    #[test]
    fn triangle_derivatives_match_finite_differences(p in point()) {
        let t = triangle();
        prop_assume!(same_region(&p, |q| t.region(q)));
        check_derivatives(&t, &p)?;
    }

    #[test]
    fn arc_derivatives_match_finite_differences(p in point()) {
        let a = arc();
        let (c, ..) = a.parameters();
        prop_assume!((p - c).norm() > 1e-2);
        prop_assume!(same_region(&p, |q| a.region(q)));
        check_derivatives(&a, &p)?;
    }

    #[test]
    fn placed_derivatives_match_finite_differences(p in point()) {
        let f = placed();
        prop_assume!(same_region(&p, |q| {
            let local = f.world_from_local.inverse_transform_point(&(*q).into()).coords;
            f.field.region(&local)
        }));
        check_derivatives(&f, &p)?;
    }

    #[test]
    fn scaled_fields_are_distances_with_matching_derivatives(p in point(), s in 0.2..5.0f64) {
        let base = Circle::new(Vector2::new(0.3, -0.2), 0.7).unwrap();
        let scaled = crate::Scaled { field: base, scale: s };
        // A scaled circle is the circle with scaled centre and radius.
        let exact = Circle::new(s * Vector2::new(0.3, -0.2), s * 0.7).unwrap();
        prop_assume!((p - exact.center()).norm() > 1e-3);
        let (a, b) = (scaled.distance_gradient_hessian(&p), exact.distance_gradient_hessian(&p));
        prop_assert!((a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).norm() < 1e-12);
        prop_assert!((a.2 - b.2).norm() < 1e-9 * (1.0 + b.2.norm()));
    }

    #[test]
    fn gradients_are_unit_vectors_off_the_singular_points(p in point()) {
        let shapes = [
            Shape2::Circle(circle()),
            Shape2::Rectangle(placed()),
            Shape2::Triangle(triangle()),
            Shape2::Arc(arc()),
        ];
        for s in &shapes {
            let (d, g) = s.distance_and_gradient(&p);
            if d > 0.0 {
                prop_assert!((g.norm() - 1.0).abs() < 1e-12, "{s:?} at {p}: |g| = {}", g.norm());
            }
        }
    }

    #[test]
    fn circle_is_exact_and_signed(p in point()) {
        let c = circle();
        let brute = (0..40_000)
            .map(|i| {
                let a = 2.0 * PI * i as f64 / 40_000.0;
                (p - c.center() - c.radius() * Vector2::new(a.cos(), a.sin())).norm()
            })
            .fold(f64::INFINITY, f64::min);
        let inside = (p - c.center()).norm() < c.radius();
        let d = c.distance(&p);
        prop_assert!((d.abs() - brute).abs() < 2e-4);
        prop_assert_eq!(d < 0.0, inside);
    }

    #[test]
    fn rectangle_is_exact_and_signed(p in point()) {
        let f = placed();
        let corners = rectangle_corners(&f.field).map(|c| (f.world_from_local * nalgebra::Point2::from(c)).coords);
        let local = f.world_from_local.inverse_transform_point(&p.into()).coords - f.field.center();
        let inside = local.x.abs() < f.field.half_extents().x && local.y.abs() < f.field.half_extents().y;
        let d = f.distance(&p);
        prop_assert!((d.abs() - polyline_distance(&p, &corners)).abs() < 2e-4);
        prop_assert_eq!(d < 0.0, inside);
    }

    #[test]
    fn triangle_is_exact_and_signed(p in point()) {
        let t = triangle();
        let [a, b, c] = t.vertices();
        // Independent inside test: barycentric coordinates all positive.
        let m = Matrix2::from_columns(&[b - a, c - a]);
        let l = m.lu().solve(&(p - a)).unwrap();
        let inside = l.x > 0.0 && l.y > 0.0 && l.x + l.y < 1.0;
        let d = t.distance(&p);
        prop_assert!((d.abs() - polyline_distance(&p, &[a, b, c])).abs() < 2e-4);
        prop_assert_eq!(d < 0.0, inside);
    }

    #[test]
    fn arc_is_exact(p in point()) {
        // Brute force from the definition: distance to the sampled centre-line arc, minus the
        // half thickness.
        let a = arc();
        let (c, radius, w, mid, half) = a.parameters();
        let brute = (0..=40_000)
            .map(|i| {
                let ang = mid - half + 2.0 * half * i as f64 / 40_000.0;
                (p - c - radius * Vector2::new(ang.cos(), ang.sin())).norm()
            })
            .fold(f64::INFINITY, f64::min);
        prop_assert!((a.distance(&p) - (brute - w)).abs() < 2e-4);
    }
}

#[test]
fn arc_is_concave() {
    // The midpoint of the two end points lies outside the arc although both ends are inside:
    // the shape is not convex.
    let a = arc();
    let [e1, e2] = a.end_points();
    assert!(a.distance(&e1) < 0.0 && a.distance(&e2) < 0.0);
    assert!(a.distance(&((e1 + e2) / 2.0)) > 0.0);
}

#[test]
fn singular_points_have_defined_finite_values() {
    let c = circle();
    let (d, g, h) = c.distance_gradient_hessian(&c.center());
    assert_eq!((d, g, h), (-c.radius(), Vector2::zeros(), Matrix2::zeros()));
    let a = arc();
    let (center, radius, w, ..) = a.parameters();
    let (d, g, _) = a.distance_gradient_hessian(&center);
    assert_eq!((d, g), (radius - w, Vector2::zeros()));
    let [e1, _] = a.end_points();
    let (d, g, h) = a.distance_gradient_hessian(&e1);
    assert!(
        (d + w).abs() < 1e-12 && (g.norm() - 1.0).abs() < 1e-12 && h.iter().all(|v| v.is_finite())
    );
    let r = rectangle();
    let (d, g, _) = r.distance_gradient_hessian(&r.center());
    assert_eq!(d, -0.4);
    assert_eq!(g, Vector2::new(0.0, 1.0));
    for v in triangle().vertices() {
        let (d, g, h) = triangle().distance_gradient_hessian(&v);
        assert!(
            d.abs() < 1e-15 && (g.norm() - 1.0).abs() < 1e-12 && h.iter().all(|x| x.is_finite())
        );
    }
}

#[test]
fn invalid_parameters_are_rejected() {
    let o = Vector2::zeros();
    assert!(Circle::new(o, 0.0).is_err());
    assert!(Circle::new(Vector2::new(f64::NAN, 0.0), 1.0).is_err());
    assert!(Rectangle::new(o, Vector2::new(1.0, -1.0)).is_err());
    assert!(Triangle::new(o, Vector2::new(1.0, 1.0), Vector2::new(2.0, 2.0)).is_err());
    assert!(Arc::new(o, 1.0, 1.5, 0.0, 1.0).is_err());
    assert!(Arc::new(o, 1.0, 0.1, 0.0, PI).is_err());
    assert!(Arc::new(o, 1.0, 0.1, f64::INFINITY, 1.0).is_err());
}

#[test]
fn batch_helpers_match_single_queries_and_check_lengths() {
    let s = Shape2::Triangle(triangle());
    let pts: Vec<_> = (0..7)
        .map(|i| Vector2::new(0.3 * i as f64 - 1.0, 0.1 * i as f64))
        .collect();
    let mut vals = vec![0.0; 7];
    let mut grads = vec![Vector2::zeros(); 7];
    s.distances_and_gradients_into(&pts, &mut vals, &mut grads)
        .unwrap();
    for ((p, v), g) in pts.iter().zip(&vals).zip(&grads) {
        assert_eq!((*v, *g), s.distance_and_gradient(p));
    }
    assert!(s.distances_into(&pts, &mut vals[..3]).is_err());
}
