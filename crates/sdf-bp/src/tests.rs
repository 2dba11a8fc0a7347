use fields::testing::any_finite;
use fields::{Circle, DistanceField, DistanceFieldHessian, Vector, fd};
use nalgebra::{Vector2, Vector3};
use proptest::prelude::*;

use crate::{BernsteinSdf, BpError, FitConfig, MAX_BASIS, fit};

fn grid2(lo: f64, hi: f64, k: usize) -> Vec<Vector2<f64>> {
    let t = |i: usize| lo + (hi - lo) * i as f64 / (k - 1) as f64;
    (0..k * k)
        .map(|i| Vector2::new(t(i % k), t(i / k)))
        .collect()
}

/// A field with pseudo-random weights (deterministic), for derivative checks.
fn wiggly<const D: usize>(n: usize, lower: Vector<D>, upper: Vector<D>) -> BernsteinSdf<D> {
    let m = n.pow(D as u32);
    let weights = (0..m)
        .map(|i| ((i as f64 * 12.9898).sin() * 43_758.545).fract())
        .collect();
    BernsteinSdf::new(n, lower, upper, weights).unwrap()
}

#[test]
fn a_polynomial_of_the_basis_degree_is_reproduced_exactly_in_2d() {
    // Degree 7 in x, 5 in y: inside the span of n = 8 on any box.
    let p = |x: &Vector2<f64>| {
        0.3 + x[0] - 2.0 * x[0] * x[1] + 0.5 * x[1].powi(3) - 0.1 * x[0].powi(7) * x[1].powi(5)
    };
    let (lo, hi) = (Vector2::new(-1.5, -0.5), Vector2::new(0.5, 1.2));
    let points: Vec<_> = grid2(0.0, 1.0, 30)
        .into_iter()
        .map(|u| lo + (hi - lo).component_mul(&u))
        .collect();
    let values: Vec<f64> = points.iter().map(p).collect();
    let mut config = FitConfig::new(8, lo, hi);
    config.ridge = 0.0;
    let (field, stats) = fit(&config, &points, &values, None).unwrap();
    assert!(stats.max_value_residual < 1e-9, "{stats:?}");
    for i in 0..200 {
        let u = Vector2::new(((i as f64) * 0.618).fract(), ((i as f64) * 0.377).fract());
        let x = lo + (hi - lo).component_mul(&u);
        assert!((field.distance(&x) - p(&x)).abs() < 1e-9, "at {x:?}");
    }
}

#[test]
fn a_polynomial_of_the_basis_degree_is_reproduced_exactly_in_3d_with_its_gradient() {
    let p = |x: &Vector3<f64>| x[0] * x[1] * x[2] - x[0].powi(3) + 2.0 * x[2].powi(2) - 0.25;
    let dp = |x: &Vector3<f64>| {
        Vector3::new(
            x[1] * x[2] - 3.0 * x[0].powi(2),
            x[0] * x[2],
            x[0] * x[1] + 4.0 * x[2],
        )
    };
    let (lo, hi) = (Vector3::new(-1.0, 0.0, -0.5), Vector3::new(1.0, 2.0, 0.5));
    let k = 9;
    let points: Vec<Vector3<f64>> = (0..k * k * k)
        .map(|i| {
            let u = Vector3::new(
                (i % k) as f64 / (k - 1) as f64,
                (i / k % k) as f64 / (k - 1) as f64,
                (i / (k * k)) as f64 / (k - 1) as f64,
            );
            lo + (hi - lo).component_mul(&u)
        })
        .collect();
    let values: Vec<f64> = points.iter().map(p).collect();
    let gradients: Vec<Vector3<f64>> = points.iter().map(dp).collect();
    let mut config = FitConfig::new(4, lo, hi);
    config.ridge = 0.0;
    let (field, _) = fit(&config, &points, &values, Some(&gradients)).unwrap();
    for i in 0..100 {
        let f = i as f64;
        let u = Vector3::new(
            (f * 0.618).fract(),
            (f * 0.377).fract(),
            (f * 0.1234).fract(),
        );
        let x = lo + (hi - lo).component_mul(&u);
        let (v, g) = field.distance_and_gradient(&x);
        assert!((v - p(&x)).abs() < 1e-9);
        assert!((g - dp(&x)).norm() < 1e-8);
    }
}

fn fd_check<const D: usize>(field: &BernsteinSdf<D>, x: &Vector<D>) {
    let (v, g, h) = field.distance_gradient_hessian(x);
    assert_eq!(field.distance_and_gradient(x), (v, g));
    let step = 1e-6;
    let g_fd = fd::gradient(|y| field.distance(y), x, step);
    assert!(
        (g - g_fd).norm() < 1e-6 * (1.0 + g.norm()),
        "gradient at {x:?}: {g:?} vs {g_fd:?}"
    );
    let h_fd = fd::jacobian(|y| field.distance_and_gradient(y).1, x, step);
    assert!(
        (h - h_fd).norm() < 1e-5 * (1.0 + h.norm()),
        "Hessian at {x:?}: {h:?} vs {h_fd:?}"
    );
}

/// Points away from the box faces (`|x| ≠ 1 ± 1e-3`), where the extension's gradient jumps.
fn off_faces(v: f64) -> bool {
    ((v.abs()) - 1.0).abs() > 1e-3
}

proptest! {
    #[test]
    fn derivatives_match_finite_differences_2d(x in -2.0..2.0f64, y in -2.0..2.0f64) {
        prop_assume!(off_faces(x) && off_faces(y));
        let field = wiggly::<2>(8, Vector2::new(-1.0, -1.0), Vector2::new(1.0, 1.0));
        fd_check(&field, &Vector2::new(x, y));
    }

    #[test]
    fn derivatives_match_finite_differences_3d(
        x in -2.0..2.0f64, y in -2.0..2.0f64, z in -2.0..2.0f64,
    ) {
        prop_assume!(off_faces(x) && off_faces(y) && off_faces(z));
        let field = wiggly::<3>(6, Vector3::new(-1.0, -1.0, -1.0), Vector3::new(1.0, 1.0, 1.0));
        fd_check(&field, &Vector3::new(x, y, z));
    }

    #[test]
    fn the_extension_is_continuous_and_grows_like_the_distance_to_the_box(
        t in 0.0..1.0f64, r in 0.0..3.0f64, side in 0usize..4,
    ) {
        let field = wiggly::<2>(8, Vector2::new(-1.0, -1.0), Vector2::new(1.0, 1.0));
        let s = 2.0 * t - 1.0;
        let (face, normal) = match side {
            0 => (Vector2::new(1.0, s), Vector2::new(1.0, 0.0)),
            1 => (Vector2::new(-1.0, s), Vector2::new(-1.0, 0.0)),
            2 => (Vector2::new(s, 1.0), Vector2::new(0.0, 1.0)),
            _ => (Vector2::new(s, -1.0), Vector2::new(0.0, -1.0)),
        };
        let on = field.distance(&face);
        let out = field.distance(&(face + r * normal));
        prop_assert!((out - on - r).abs() < 1e-12);
        let just_inside = field.distance(&(face - 1e-9 * normal));
        prop_assert!((just_inside - on).abs() < 1e-7);
    }
}

#[test]
fn a_fitted_circle_has_the_right_sign_and_a_small_surface_error() {
    let circle = Circle::new(Vector2::new(0.1, -0.2), 0.5).unwrap();
    let points = grid2(-1.0, 1.0, 100);
    let values: Vec<f64> = points.iter().map(|p| circle.distance(p)).collect();
    let gradients: Vec<_> = points
        .iter()
        .map(|p| circle.distance_and_gradient(p).1)
        .collect();
    let config = FitConfig::new(8, Vector2::new(-1.0, -1.0), Vector2::new(1.0, 1.0));
    let (field, stats) = fit(&config, &points, &values, Some(&gradients)).unwrap();
    // The cone at the centre (|∇²Γ| = ∞) dominates the residual; the surface is what matters.
    assert!(stats.rms_value_residual < 0.02, "{stats:?}");
    for (p, sign) in [
        (Vector2::new(0.1, -0.2), -1.0),
        (Vector2::new(0.3, 0.0), -1.0),
        (Vector2::new(0.9, 0.7), 1.0),
        (Vector2::new(-0.9, -0.9), 1.0),
        (Vector2::new(5.0, 0.0), 1.0),
    ] {
        assert_eq!(field.distance(&p).signum(), sign, "at {p:?}");
    }
    for k in 0..64 {
        let a = k as f64 / 64.0 * std::f64::consts::TAU;
        let on = circle.center() + 0.5 * Vector2::new(a.cos(), a.sin());
        assert!(
            field.distance(&on).abs() < 0.01,
            "surface error at angle {a}"
        );
    }
}

#[test]
fn bad_construction_and_fit_inputs_are_typed_errors() {
    let (lo, hi) = (Vector2::new(-1.0, -1.0), Vector2::new(1.0, 1.0));
    assert!(matches!(
        BernsteinSdf::new(1, lo, hi, vec![0.0]),
        Err(BpError::BasisSize { n: 1, .. })
    ));
    assert!(matches!(
        BernsteinSdf::new(MAX_BASIS + 1, lo, hi, vec![]),
        Err(BpError::BasisSize { .. })
    ));
    assert!(matches!(
        BernsteinSdf::new(2, hi, lo, vec![0.0; 4]),
        Err(BpError::InvalidBox { axis: 0 })
    ));
    assert!(matches!(
        BernsteinSdf::new(2, lo, Vector2::new(1.0, f64::NAN), vec![0.0; 4]),
        Err(BpError::InvalidBox { axis: 1 })
    ));
    assert!(matches!(
        BernsteinSdf::new(2, lo, hi, vec![0.0; 3]),
        Err(BpError::Weights {
            expected: 4,
            found: 3
        })
    ));
    assert!(matches!(
        BernsteinSdf::new(2, lo, hi, vec![0.0, 1.0, f64::INFINITY, 0.0]),
        Err(BpError::Weights { .. })
    ));
    let points = grid2(-1.0, 1.0, 10);
    let values = vec![0.0; points.len()];
    let config = FitConfig::new(3, lo, hi);
    assert!(matches!(
        fit(&config, &points, &values[1..], None),
        Err(BpError::Samples(_))
    ));
    assert!(matches!(
        fit(&config, &points[..5], &values[..5], None),
        Err(BpError::Samples(_))
    ));
    let mut outside = points.clone();
    outside[7] = Vector2::new(1.5, 0.0);
    assert!(matches!(
        fit(&config, &outside, &values, None),
        Err(BpError::SampleOutsideBox { index: 7 })
    ));
    let mut nan = values.clone();
    nan[3] = f64::NAN;
    assert!(matches!(
        fit(&config, &points, &nan, None),
        Err(BpError::SampleOutsideBox { index: 3 })
    ));
    let mut bad = config;
    bad.surface_band = 0.0;
    assert!(matches!(
        fit(&bad, &points, &values, None),
        Err(BpError::Config(_))
    ));
    bad = config;
    bad.ridge = -1.0;
    assert!(matches!(
        fit(&bad, &points, &values, None),
        Err(BpError::Config(_))
    ));
}

#[test]
fn operation_counts_by_hand() {
    // n = 3 (m = 2), D = 2. One axis: u 2, elevations 3 + 6, first derivatives 6, second 12:
    // 29. Contraction with the Hessian: last axis 3 × 6 = 18; axis 0 (r = 1) per function
    // 18 + 4 + 2 + 6 = 30, × 3 = 90. Offset and norm 6, gradient 2, Hessian 6.
    let f = wiggly::<2>(3, Vector2::new(-1.0, -1.0), Vector2::new(1.0, 1.0));
    assert_eq!(f.flops(true).arithmetic, 2 * 29 + 90 + 6 + 2 + 6);
    // Without: last axis 3 × 4 = 12; axis 0 per function 12 + 6 = 18, × 3 = 54.
    assert_eq!(f.flops(false).arithmetic, 2 * 29 + 54 + 6 + 2);
    // n = 8, D = 3 with the Hessian. One axis: 2 + 3·7 + 3·21 + 16 + 32 = 134. Last axis
    // 8 × 6 = 48; axis 1 (r = 1): 8 × (48 + 4 + 2 + 6) = 480; axis 0 (r = 2):
    // 8 × (480 + 4 + 4 + 2 + 4 + 6) = 4000. Offset and norm 9, gradient 3, Hessian 12.
    let g = wiggly::<3>(
        8,
        Vector3::new(-1.0, -1.0, -1.0),
        Vector3::new(1.0, 1.0, 1.0),
    );
    assert_eq!(g.flops(true).arithmetic, 3 * 134 + 4000 + 9 + 3 + 12);
    assert_eq!(g.flops(true).library_calls, 0);
    // The value alone: the same bases; last axis 3 × 2 = 6, axis 0 per function 6 + 2 = 8,
    // × 3 = 24; offset and norm 6. For n = 8, D = 3: 16, then 8 × 18 = 144, 8 × 146 = 1168.
    assert_eq!(f.flops_value().arithmetic, 2 * 29 + 24 + 6);
    assert_eq!(g.flops_value().arithmetic, 3 * 134 + 1168 + 9);
}

#[test]
fn restricting_one_axis_matches_the_reparametrised_polynomial() {
    // P(u) = u: coefficients (0, 1); on [0.25, 0.75] it runs from 0.25 to 0.75.
    let mut line = [0.0, 1.0];
    crate::subdivide::restrict(&mut line, 2, &[(0.25, 0.75)]);
    assert_eq!(line, [0.25, 0.75]);
    // P(u) = u²: coefficients (0, 0, 1); on [a, b], P(a + (b − a)s) has (a², ab, b²).
    let mut square = [0.0, 0.0, 1.0];
    crate::subdivide::restrict(&mut square, 3, &[(0.2, 0.6)]);
    for (got, want) in square.iter().zip([0.04, 0.12, 0.36]) {
        assert!((got - want).abs() < 1e-15, "{square:?}");
    }
    // A point: every coefficient becomes the value there.
    let mut cubic = [1.0, -2.0, 0.5, 3.0];
    crate::subdivide::restrict(&mut cubic, 4, &[(0.3, 0.3)]);
    let u: f64 = 0.3;
    let v = 1.0 - u;
    let p = v.powi(3) - 2.0 * 3.0 * u * v * v + 0.5 * 3.0 * u * u * v + 3.0 * u.powi(3);
    assert!(
        cubic.iter().all(|c| (c - p).abs() < 1e-14),
        "{cubic:?} vs {p}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// The restriction's coefficients bound the field on every sub-box, and pin it on a point.
    #[test]
    fn sub_box_ranges_bound_the_polynomial(
        n in 2usize..9,
        corners in prop::array::uniform6(0.0f64..1.0),
        at in prop::array::uniform3(0.0f64..1.0),
    ) {
        let field = wiggly::<3>(n, Vector3::new(-1.0, 0.0, 2.0), Vector3::new(1.0, 0.5, 3.0));
        let phys = |u: [f64; 3]| Vector3::new(-1.0 + 2.0 * u[0], 0.5 * u[1], 2.0 + u[2]);
        let lo = [0, 1, 2].map(|k| corners[k].min(corners[k + 3]));
        let hi = [0, 1, 2].map(|k| corners[k].max(corners[k + 3]));
        let (min, max) = field.range_on(&phys(lo), &phys(hi));
        let inside = phys([0, 1, 2].map(|k| lo[k] + (hi[k] - lo[k]) * at[k]));
        let v = field.distance(&inside);
        prop_assert!(min - 1e-12 <= v && v <= max + 1e-12, "{min} ≤ {v} ≤ {max}");
        // The whole box's range is the weights' range; a point's is its value.
        let (wmin, wmax) = field.range_on(&phys([0.0; 3]), &phys([1.0; 3]));
        let (fmin, fmax) = crate::subdivide::range(field.weights());
        prop_assert!((wmin - fmin).abs() < 1e-12 && (wmax - fmax).abs() < 1e-12);
        let (pmin, pmax) = field.range_on(&inside, &inside);
        prop_assert!((pmin - v).abs() < 1e-12 && (pmax - v).abs() < 1e-12, "{pmin} {pmax} {v}");
    }
}

#[test]
fn cell_minima_equal_each_cell_restricted_on_its_own() {
    for (axes, n, cells) in [(2usize, 5usize, 3usize), (3, 4, 2)] {
        let w: Vec<f64> = (0..n.pow(axes as u32))
            .map(|i| ((i as f64 * 7.31).sin() * 91.7).fract())
            .collect();
        let got = crate::subdivide::cell_minima(&w, n, axes, cells);
        assert_eq!(got.len(), cells.pow(axes as u32));
        for (index, &m) in got.iter().enumerate() {
            // Cell `index` in row-major order, the last axis fastest.
            let intervals: Vec<(f64, f64)> = (0..axes)
                .map(|a| {
                    let i = index / cells.pow((axes - 1 - a) as u32) % cells;
                    (i as f64 / cells as f64, (i + 1) as f64 / cells as f64)
                })
                .collect();
            let mut c = w.clone();
            crate::subdivide::restrict(&mut c, n, &intervals);
            assert_eq!(
                m,
                crate::subdivide::range(&c).0,
                "{axes} axes, cell {index}"
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    // A query is total: any finite point has a finite value, gradient and Hessian, and far out
    // the value is the distance to the box (it saturates only at f64::MAX).
    #[test]
    fn every_finite_point_has_a_finite_answer(
        x in any_finite(), y in any_finite(), z in any_finite(),
    ) {
        let f2 = wiggly::<2>(5, Vector::<2>::new(-1.0, -0.5), Vector::<2>::new(1.0, 0.5));
        let p2 = Vector::<2>::new(x, y);
        let (v, g, h) = f2.distance_gradient_hessian(&p2);
        prop_assert!(v.is_finite() && g.iter().all(|c| c.is_finite()) && h.iter().all(|c| c.is_finite()),
            "{p2:?}: {v} {g:?} {h:?}");
        let far = p2.amax();
        if far > 1e6 && far < 1e300 {
            // The distance to the box is within its size of ‖p‖, and the gradient points out.
            let length = far * (p2 / far).norm();
            prop_assert!((v - length).abs() <= 2.5 + 1e-9 * far, "{p2:?}: {v}");
            // Where every axis is clamped the gradient is the unit normal out of the box (along
            // an axis that is not, the polynomial's slope on the face survives).
            if p2.iter().all(|c| c.abs() > 1e6) {
                prop_assert!((g.norm() - 1.0).abs() < 1e-9, "{p2:?}: {g:?}");
            }
        }
        let f3 = wiggly::<3>(3, Vector::<3>::repeat(-1.0), Vector::<3>::repeat(1.0));
        let p3 = Vector::<3>::new(x, y, z);
        let (v, g, h) = f3.distance_gradient_hessian(&p3);
        prop_assert!(v.is_finite() && g.iter().all(|c| c.is_finite()) && h.iter().all(|c| c.is_finite()),
            "{p3:?}: {v} {g:?} {h:?}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    // The value alone is the value with the derivatives, to the last bit: inside the box, on
    // its extension, and out where the squares overflow.
    #[test]
    fn the_value_alone_is_the_value_with_the_gradient(
        x in any_finite(), y in any_finite(), z in any_finite(),
        u in prop::array::uniform3(-1.5f64..1.5),
    ) {
        let f3 = wiggly::<3>(7, Vector::<3>::repeat(-1.0), Vector::<3>::new(1.0, 0.5, 2.0));
        for p in [Vector::<3>::new(x, y, z), Vector::<3>::from(u)] {
            let (v, _) = f3.distance_and_gradient(&p);
            prop_assert_eq!(f3.distance(&p).to_bits(), v.to_bits(), "{:?}", p);
        }
        let f2 = wiggly::<2>(5, Vector::<2>::new(-1.0, -0.5), Vector::<2>::new(1.0, 0.5));
        let p2 = Vector::<2>::new(x, u[1]);
        prop_assert_eq!(f2.distance(&p2).to_bits(), f2.distance_and_gradient(&p2).0.to_bits());
        // The value sums the last two axes from swapped weights: every number of axes, and
        // the robot links' degree (n = 14).
        let f14 = wiggly::<3>(14, Vector::<3>::repeat(-1.0), Vector::<3>::new(1.0, 0.5, 2.0));
        let p14 = Vector::<3>::from(u);
        prop_assert_eq!(f14.distance(&p14).to_bits(), f14.distance_and_gradient(&p14).0.to_bits());
        let f1 = wiggly::<1>(6, Vector::<1>::new(-1.0), Vector::<1>::new(1.0));
        let p1 = Vector::<1>::new(u[2]);
        prop_assert_eq!(f1.distance(&p1).to_bits(), f1.distance_and_gradient(&p1).0.to_bits());
        let f4 = wiggly::<4>(4, Vector::<4>::repeat(-1.0), Vector::<4>::repeat(1.0));
        let p4 = Vector::<4>::new(u[0], u[1], u[2], x.clamp(-2.0, 2.0));
        prop_assert_eq!(f4.distance(&p4).to_bits(), f4.distance_and_gradient(&p4).0.to_bits());
        // Compiled for each instruction set: the same bits.
        let full = f14.distance_and_gradient(&p14).0.to_bits();
        let four = f4.distance_and_gradient(&p4).0.to_bits();
        for isa in fields::simd::Isa::ALL {
            prop_assert_eq!(f14.distance_at(isa, &p14).to_bits(), full, "{}", isa.name());
            prop_assert_eq!(f4.distance_at(isa, &p4).to_bits(), four, "{}", isa.name());
        }
    }
}

#[test]
fn far_points_keep_their_distance_and_direction() {
    let f = wiggly::<2>(5, Vector::<2>::new(-1.0, -0.5), Vector::<2>::new(1.0, 0.5));
    // 1e200: the squares overflow; the scaled length is exact to rounding.
    let (v, g) = f.distance_and_gradient(&Vector::<2>::new(3e200, 4e200));
    assert!((v / 5e200 - 1.0).abs() < 1e-12, "{v}");
    assert!((g - Vector::<2>::new(0.6, 0.8)).norm() < 1e-12, "{g:?}");
    // At the top of the range the value saturates at f64::MAX, still finite.
    let (v, g) = f.distance_and_gradient(&Vector::<2>::new(f64::MAX, f64::MAX));
    assert_eq!(v, f64::MAX);
    assert!((g - Vector::<2>::repeat(std::f64::consts::FRAC_1_SQRT_2)).norm() < 1e-12);
}
