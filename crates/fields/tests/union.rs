//! The union of several distance fields: the minimum, its derivatives checked by finite
//! differences, the distance to the union checked against sampled boundaries, the tie rule.

use fields::{Circle, DistanceField, DistanceFieldHessian, Rectangle, Shape2, Union, fd};
use nalgebra::Vector2;
use proptest::prelude::*;

fn two_circles() -> Union<Circle> {
    Union::new(vec![
        Circle::new(Vector2::new(-1.0, 0.0), 0.5).unwrap(),
        Circle::new(Vector2::new(1.5, 0.5), 0.8).unwrap(),
    ])
    .unwrap()
}

/// The distance from `p` to the nearest of many points on both circles' boundaries.
fn sampled_distance(p: &Vector2<f64>) -> f64 {
    let mut best = f64::INFINITY;
    for (c, r) in [
        (Vector2::new(-1.0, 0.0), 0.5),
        (Vector2::new(1.5, 0.5), 0.8),
    ] {
        for k in 0..20_000 {
            let a = k as f64 / 20_000.0 * std::f64::consts::TAU;
            best = best.min((p - (c + r * Vector2::new(a.cos(), a.sin()))).norm());
        }
    }
    best
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn outside_both_it_is_the_distance_to_the_union(x in -4.0f64..4.0, y in -4.0f64..4.0) {
        let p = Vector2::new(x, y);
        let u = two_circles();
        let d = u.distance(&p);
        prop_assume!(d > 0.0);
        // The samples lie on the boundaries, so they are never nearer than the union. On a
        // circle of radius r they are at most s/2 (s ≤ 2π·0.8/20000 ≈ 2.5e-4) along the arc
        // from the nearest point, which puts them farther by at most (r + d)/r · (s/2)²/(2d):
        // large near a boundary (the first bound, 1e-6 everywhere, failed at d = 1.2 mm).
        let sampled = sampled_distance(&p);
        let s = std::f64::consts::TAU * 0.8 / 20_000.0;
        let bound = (0.5 + d) / 0.5 * (s / 2.0).powi(2) / (2.0 * d) + 1e-12;
        prop_assert!(sampled - d >= -1e-12, "{} vs {}", d, sampled);
        prop_assert!(sampled - d <= bound, "{} vs {} (bound {})", d, sampled, bound);
    }

    #[test]
    fn gradient_and_hessian_match_finite_differences(x in -4.0f64..4.0, y in -4.0f64..4.0) {
        let p = Vector2::new(x, y);
        let u = two_circles();
        let [a, b] = [&u.parts()[0], &u.parts()[1]];
        // Away from the bisector and the centres, where the union is smooth.
        prop_assume!((a.distance(&p) - b.distance(&p)).abs() > 1e-3);
        prop_assume!((p - Vector2::new(-1.0, 0.0)).norm() > 1e-2);
        prop_assume!((p - Vector2::new(1.5, 0.5)).norm() > 1e-2);
        let (d, g, h) = u.distance_gradient_hessian(&p);
        prop_assert_eq!(d, u.distance(&p));
        let g_fd = fd::gradient(|q| u.distance(q), &p, 1e-6);
        prop_assert!((g - g_fd).norm() < 1e-6, "{} vs {}", g, g_fd);
        prop_assert_eq!(g, u.distance_and_gradient(&p).1);
        let h_fd = fd::jacobian(|q| u.distance_and_gradient(q).1, &p, 1e-6);
        prop_assert!((h - h_fd).norm() < 1e-4 * h.norm().max(1.0), "{} vs {}", h, h_fd);
    }
}

#[test]
fn the_nearest_part_is_named_and_ties_go_to_the_first() {
    let u = two_circles();
    assert_eq!(u.nearest(&Vector2::new(-1.0, 2.0)).0, 0);
    assert_eq!(u.nearest(&Vector2::new(2.0, 2.0)).0, 1);
    // Two equal circles mirrored about x = 0: on the axis both are as near, the first wins.
    let left = Circle::new(Vector2::new(-1.0, 0.0), 0.5).unwrap();
    let right = Circle::new(Vector2::new(1.0, 0.0), 0.5).unwrap();
    let mirrored = Union::new(vec![left, right]).unwrap();
    let (k, d, g) = mirrored.nearest(&Vector2::new(0.0, 1.0));
    assert_eq!(k, 0);
    assert_eq!((d, g), left.distance_and_gradient(&Vector2::new(0.0, 1.0)));
    let (_, gh, _) = mirrored.distance_gradient_hessian(&Vector2::new(0.0, 1.0));
    assert_eq!(gh, g);
}

#[test]
fn a_union_of_one_is_the_part_and_an_empty_one_is_an_error() {
    let box_ = Shape2::Rectangle(fields::Placed2::new(
        Rectangle::new(Vector2::new(0.0, 0.0), Vector2::new(1.0, 0.5)).unwrap(),
        Vector2::new(0.3, -0.2),
        0.4,
    ));
    let one = Union::new(vec![box_]).unwrap();
    for p in [
        Vector2::new(2.0, 1.0),
        Vector2::new(0.3, -0.2),
        Vector2::new(-1.0, 0.1),
    ] {
        assert_eq!(
            one.distance_gradient_hessian(&p),
            box_.distance_gradient_hessian(&p)
        );
    }
    assert!(Union::<Circle>::new(Vec::new()).is_err());
}
