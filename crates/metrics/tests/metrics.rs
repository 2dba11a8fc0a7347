//! Hand-computed cases, defined degenerate cases and invariants of every metric.

use fields::{Circle, Samples, Trajectory};
use metrics::*;
use nalgebra::Vector2;
use proptest::prelude::*;

fn traj(times: Vec<f64>, f: impl Fn(f64) -> Vec<f64>) -> Trajectory {
    let dim = f(0.0).len();
    let flat = times.iter().flat_map(|&t| f(t)).collect();
    Trajectory::new(times, Samples::from_flat(dim, flat).unwrap()).unwrap()
}

fn uniform(n: usize, t1: f64) -> Vec<f64> {
    (0..n).map(|i| t1 * i as f64 / (n - 1) as f64).collect()
}

/// Uneven but smooth time stamps on [0, t1].
fn uneven(n: usize, t1: f64) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let u = i as f64 / (n - 1) as f64;
            t1 * (u + 0.1 * (std::f64::consts::PI * u).sin() * u)
        })
        .collect()
}

fn circle_path(r: f64, omega: f64, times: Vec<f64>) -> Trajectory {
    traj(times, |t| {
        vec![r * (omega * t).cos(), r * (omega * t).sin()]
    })
}

fn cfg() -> CurvatureConfig {
    CurvatureConfig::default()
}

#[test]
fn derivatives_are_exact_for_paths_quadratic_in_time() {
    let t = traj(uneven(30, 2.0), |t| vec![t * t - 1.0, 3.0 * t, 0.5 * t * t]);
    let (v, a) = derivatives(&t).unwrap();
    for (i, &time) in t.times().iter().enumerate() {
        let (vi, ai) = (v.get(i), a.get(i));
        assert!(
            (vi[0] - 2.0 * time).abs() < 1e-9
                && (vi[1] - 3.0).abs() < 1e-9
                && (vi[2] - time).abs() < 1e-9
        );
        assert!((ai[0] - 2.0).abs() < 1e-7 && ai[1].abs() < 1e-7 && (ai[2] - 1.0).abs() < 1e-7);
    }
}

#[test]
fn a_straight_line_has_zero_curvature_at_any_speed_profile() {
    // Along the direction (3, 4)/5 with position s(t) = t + t³ (accelerating).
    let t = traj(uneven(200, 1.5), |t| {
        let s = t + t * t * t;
        vec![0.6 * s + 1.0, 0.8 * s - 2.0]
    });
    assert!(max_curvature(&t, &cfg()).unwrap() < 1e-9);
    // In 4-D, where the Lagrange identity is used.
    let t4 = traj(uniform(100, 1.0), |t| vec![t, 2.0 * t, -t, 0.5 * t]);
    assert!(max_curvature(&t4, &cfg()).unwrap() < 1e-6);
}

#[test]
fn a_circle_of_radius_r_has_curvature_one_over_r() {
    for (r, omega) in [(0.5, 1.0), (2.0, 3.0), (10.0, 0.2)] {
        for times in [
            uniform(2000, 2.0 * std::f64::consts::PI / omega),
            uneven(2000, 6.0 / omega),
        ] {
            let c = circle_path(r, omega, times);
            let k = curvature(&c, &cfg()).unwrap();
            for ki in k.iter().flatten() {
                assert!((ki - 1.0 / r).abs() < 1e-3 / r, "r = {r}: κ = {ki}");
            }
            assert!(k.iter().all(|k| k.is_some()));
            // Acceleration of uniform circular motion is r ω².
            let a = max_acceleration(&c).unwrap();
            assert!((a - r * omega * omega).abs() < 1e-3 * r * omega * omega);
        }
    }
    // A helix in 3-D: κ = r / (r² + c²).
    let (r, c) = (1.5, 0.5);
    let h = traj(uniform(3000, 6.0), |t| {
        vec![r * t.cos(), r * t.sin(), c * t]
    });
    let k = max_curvature(&h, &cfg()).unwrap();
    assert!((k - r / (r * r + c * c)).abs() < 1e-4);
}

#[test]
fn rfc_and_mj_compare_two_circles() {
    let small = circle_path(1.0, 1.0, uniform(3000, 6.0));
    let large = circle_path(2.0, 1.0, uniform(1500, 6.0));
    assert!((rfc(&small, &large, &cfg()).unwrap() - 0.5).abs() < 1e-4);
    assert!((mj(&small, &large).unwrap() - 1.0).abs() < 1e-4);
    assert_eq!(rfc(&small, &small, &cfg()).unwrap(), 0.0);
    let three_d = traj(uniform(10, 1.0), |t| vec![t, t, t]);
    assert!(matches!(
        rfc(&small, &three_d, &cfg()),
        Err(MetricError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        mj(&small, &three_d),
        Err(MetricError::DimensionMismatch { .. })
    ));
}

#[test]
fn too_few_points_and_zero_speed_are_defined_errors() {
    let two = traj(vec![0.0, 1.0], |t| vec![t, 0.0]);
    assert!(matches!(
        derivatives(&two),
        Err(MetricError::TooShort {
            needed: 3,
            found: 2,
            ..
        })
    ));
    assert!(matches!(
        max_curvature(&two, &cfg()),
        Err(MetricError::TooShort { .. })
    ));
    assert!(matches!(
        max_acceleration(&two),
        Err(MetricError::TooShort { .. })
    ));
    let resting = traj(uniform(10, 1.0), |_| vec![1.0, 2.0]);
    assert!(matches!(
        max_curvature(&resting, &cfg()),
        Err(MetricError::NoDefinedSamples { .. })
    ));
    assert_eq!(max_acceleration(&resting).unwrap(), 0.0);
    // A path that stops: repeated end points are excluded from the curvature, not NaN.
    let stops = traj(uniform(60, 1.0), |t| {
        let s = t.min(0.5);
        vec![s.cos(), s.sin()]
    });
    let k = curvature(&stops, &cfg()).unwrap();
    assert!(k.iter().rev().take(20).all(|k| k.is_none()));
    assert!(max_curvature(&stops, &cfg()).unwrap().is_finite());
    let bad = CurvatureConfig {
        min_speed_fraction: 1.0,
    };
    assert!(matches!(
        max_curvature(&stops, &bad),
        Err(MetricError::InvalidConfig(_))
    ));
}

fn line_1d(values: &[f64]) -> Samples {
    Samples::from_flat(1, values.to_vec()).unwrap()
}

#[test]
fn dtw_and_dtwd_hand_computed() {
    let a = line_1d(&[0.0, 1.0, 2.0]);
    let b = line_1d(&[0.0, 2.0]);
    // Cost matrix [[0,2],[1,1],[2,0]]: best alignment (0,0),(1,0),(2,1) costs 1.
    assert_eq!(dtw(&a, &b).unwrap(), 1.0);
    assert_eq!(dtw(&b, &a).unwrap(), 1.0);
    // Nearest distances: a→b 0 + 1 + 0, b→a 0 + 0.
    assert_eq!(dtwd(&a, &b).unwrap(), 1.0);
    assert_eq!(dtwd(&a, &a).unwrap(), 0.0);
    assert_eq!(dtw(&a, &a).unwrap(), 0.0);
}

#[test]
fn a_shifted_copy_gives_the_known_values() {
    let n = 101;
    let base =
        Samples::from_flat(2, (0..n).flat_map(|i| [i as f64 / 100.0, 0.0]).collect()).unwrap();
    let delta = 0.003;
    let shifted =
        Samples::from_flat(2, base.iter().flat_map(|p| [p[0], p[1] + delta]).collect()).unwrap();
    assert!((dtwd(&base, &shifted).unwrap() - 2.0 * n as f64 * delta).abs() < 1e-12);
    assert!((dtw(&base, &shifted).unwrap() - n as f64 * delta).abs() < 1e-12);
    // Different lengths: the same segment sampled at 11 and 21 points. Every coarse point is
    // also a fine one; the 10 odd fine points are 0.05 from the nearest coarse point.
    let coarse = line_1d(&(0..11).map(|i| i as f64 / 10.0).collect::<Vec<_>>());
    let fine = line_1d(&(0..21).map(|i| i as f64 / 20.0).collect::<Vec<_>>());
    assert!((dtwd(&coarse, &fine).unwrap() - 0.5).abs() < 1e-12);
}

#[test]
fn distance_metrics_reject_bad_input() {
    let good = line_1d(&[0.0, 1.0]);
    let nan = line_1d(&[0.0, f64::NAN]);
    assert!(matches!(
        dtw(&good, &nan),
        Err(MetricError::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        dtwd(&nan, &good),
        Err(MetricError::NonFinite { .. })
    ));
    assert!(matches!(
        path_length(&nan),
        Err(MetricError::NonFinite { .. })
    ));
    let empty = Samples::new(1).unwrap();
    assert!(matches!(
        dtw(&good, &empty),
        Err(MetricError::TooShort { .. })
    ));
    let two_d = Samples::from_flat(2, vec![0.0, 0.0]).unwrap();
    assert!(matches!(
        dtwd(&good, &two_d),
        Err(MetricError::DimensionMismatch { .. })
    ));
    assert!(matches!(d_min(&[]), Err(MetricError::TooShort { .. })));
    assert!(matches!(
        d_min(&[1.0, f64::INFINITY]),
        Err(MetricError::NonFinite { index: 1, .. })
    ));
    assert_eq!(path_length(&empty).unwrap(), 0.0);
}

#[test]
fn path_length_of_a_polygonal_circle() {
    let n = 1000;
    let pts = Samples::from_flat(
        2,
        (0..=n)
            .flat_map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64;
                [3.0 * a.cos(), 3.0 * a.sin()]
            })
            .collect(),
    )
    .unwrap();
    // Perimeter of the inscribed regular n-gon.
    let exact = 2.0 * n as f64 * 3.0 * (std::f64::consts::PI / n as f64).sin();
    assert!((path_length(&pts).unwrap() - exact).abs() < 1e-9);
}

#[test]
fn d_min_with_a_field_is_the_closest_approach() {
    // A horizontal line at height 0.75 passes 0.25 above a unit-radius circle... of radius 0.5.
    let c = Circle::new(Vector2::zeros(), 0.5).unwrap();
    let line = Samples::from_flat(
        2,
        (0..=400)
            .flat_map(|i| [-2.0 + i as f64 / 100.0, 0.75])
            .collect(),
    )
    .unwrap();
    assert!((d_min_field(&line, &c).unwrap() - 0.25).abs() < 1e-12);
    assert_eq!(d_min(&[0.3, -0.1, 0.2]).unwrap(), -0.1);
    let three = Samples::from_flat(3, vec![0.0; 3]).unwrap();
    assert!(matches!(
        d_min_field(&three, &c),
        Err(MetricError::DimensionMismatch { .. })
    ));
}

#[test]
fn vm_is_the_mean_angle_and_skips_zero_velocities() {
    let angle = 0.3f64;
    let fc: Vec<f64> = (0..50)
        .flat_map(|i| {
            let a = i as f64 * 0.1;
            [a.cos(), a.sin()]
        })
        .collect();
    let fm: Vec<f64> = (0..50)
        .flat_map(|i| {
            let a = i as f64 * 0.1 + angle;
            [2.0 * a.cos(), 2.0 * a.sin()]
        })
        .collect();
    let (mut fc, mut fm) = (fc, fm);
    // The goal: both velocities zero; it must not count.
    fc.extend([0.0, 0.0]);
    fm.extend([0.0, 0.0]);
    let (fc, fm) = (
        Samples::from_flat(2, fc).unwrap(),
        Samples::from_flat(2, fm).unwrap(),
    );
    assert!((vm(&fc, &fm).unwrap() - angle).abs() < 1e-12);
    assert!(vm(&fc, &fc).unwrap().abs() < 1e-7);
    let opposite = Samples::from_flat(2, fc.as_flat().iter().map(|v| -v).collect()).unwrap();
    assert!((vm(&fc, &opposite).unwrap() - std::f64::consts::PI).abs() < 1e-7);
    let zeros = Samples::from_flat(2, vec![0.0; 4]).unwrap();
    assert!(matches!(
        vm(&zeros, &zeros),
        Err(MetricError::NoDefinedSamples { .. })
    ));
    assert!(matches!(
        vm(&fc, &zeros),
        Err(MetricError::LengthMismatch { .. })
    ));
}

fn path() -> impl Strategy<Value = Samples> {
    prop::collection::vec((-5.0..5.0f64, -5.0..5.0f64), 1..40).prop_map(|v| {
        Samples::from_flat(2, v.into_iter().flat_map(|(x, y)| [x, y]).collect()).unwrap()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn dtw_is_symmetric_and_bounded_below_by_each_half_of_dtwd(a in path(), b in path()) {
        let (ab, ba) = (dtw(&a, &b).unwrap(), dtw(&b, &a).unwrap());
        prop_assert!((ab - ba).abs() < 1e-9 * (1.0 + ab));
        let d = dtwd(&a, &b).unwrap();
        prop_assert!((d - dtwd(&b, &a).unwrap()).abs() < 1e-9 * (1.0 + d));
        // Every point of each path is matched at least once, at no less than its nearest
        // distance, so DTW bounds each one-sided sum of DTWD and hence half of DTWD.
        prop_assert!(ab + 1e-9 >= d / 2.0);
    }

    #[test]
    fn dtw_and_dtwd_match_the_full_cost_matrix(a in path(), b in path()) {
        // Independent: the whole cost matrix, DTW by its recursion over a full table row by
        // row, DTWD from row and column minima.
        let cost: Vec<Vec<f64>> = a
            .iter()
            .map(|p| b.iter().map(|q| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()).collect())
            .collect();
        let (n, m) = (a.len(), b.len());
        let mut table = vec![vec![f64::INFINITY; m]; n];
        for i in 0..n {
            for j in 0..m {
                let before = match (i, j) {
                    (0, 0) => 0.0,
                    (0, _) => table[0][j - 1],
                    (_, 0) => table[i - 1][0],
                    _ => table[i - 1][j - 1].min(table[i - 1][j]).min(table[i][j - 1]),
                };
                table[i][j] = cost[i][j] + before;
            }
        }
        let rows: f64 = cost.iter().map(|r| r.iter().copied().fold(f64::INFINITY, f64::min)).sum();
        let cols: f64 = (0..m).map(|j| cost.iter().map(|r| r[j]).fold(f64::INFINITY, f64::min)).sum();
        // The same operations in the same order per cell: the same bits, whatever the order
        // of the cells.
        let both = dtw_and_dtwd(&a, &b).unwrap();
        prop_assert_eq!(both.dtw, table[n - 1][m - 1]);
        prop_assert_eq!(both.dtwd, rows + cols);
        prop_assert_eq!(both.dtw, dtw(&a, &b).unwrap());
        prop_assert_eq!(both.dtwd, dtwd(&a, &b).unwrap());
    }

    #[test]
    fn curvature_scales_inversely_with_the_path(scale in 0.1..10.0f64, shift in -3.0..3.0f64) {
        let times = uneven(300, 3.0);
        let base = traj(times.clone(), |t| vec![t.cos() + 0.3 * (2.0 * t).sin(), t.sin()]);
        let scaled = traj(times, |t| vec![scale * (t.cos() + 0.3 * (2.0 * t).sin()) + shift, scale * t.sin() - shift]);
        let (k0, k1) = (max_curvature(&base, &cfg()).unwrap(), max_curvature(&scaled, &cfg()).unwrap());
        prop_assert!((k1 * scale - k0).abs() < 1e-9 * k0);
        let (a0, a1) = (max_acceleration(&base).unwrap(), max_acceleration(&scaled).unwrap());
        prop_assert!((a1 - scale * a0).abs() < 1e-9 * scale * a0);
    }
}
