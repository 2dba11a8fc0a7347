//! DTW, DTWD (alone and from the one shared pass) and RFC of two 1000-point rollouts (the LASA
//! resolution).

use criterion::{Criterion, criterion_group, criterion_main};
use fields::{Samples, Trajectory};
use std::hint::black_box;

fn rollout(phase: f64) -> Trajectory {
    let times: Vec<f64> = (0..1000).map(|i| i as f64 * 0.01).collect();
    let flat = times
        .iter()
        .flat_map(|&t| [t.cos() + phase, (2.0 * t).sin()])
        .collect();
    Trajectory::new(times, Samples::from_flat(2, flat).unwrap()).unwrap()
}

fn metrics(c: &mut Criterion) {
    let (a, b) = (rollout(0.0), rollout(0.1));
    let cfg = metrics::CurvatureConfig::default();
    c.bench_function("dtw_1000x1000", |bench| {
        bench.iter(|| metrics::dtw(black_box(a.states()), b.states()))
    });
    c.bench_function("dtwd_1000x1000", |bench| {
        bench.iter(|| metrics::dtwd(black_box(a.states()), b.states()))
    });
    c.bench_function("dtw_and_dtwd_1000x1000", |bench| {
        bench.iter(|| metrics::dtw_and_dtwd(black_box(a.states()), b.states()))
    });
    c.bench_function("rfc_1000", |bench| {
        bench.iter(|| metrics::rfc(black_box(&a), &b, &cfg))
    });
}

criterion_group!(benches, metrics);
criterion_main!(benches);
