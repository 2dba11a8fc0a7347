//! One query of the hourglass network SDF (value + gradient, and with the Hessian), 2-D.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fields::simd::Isa;
use fields::{DistanceField, DistanceFieldHessian};
use nalgebra::Vector2;
use sdf_mlp::{Activation, MlpSdf, MlpWeights};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let w = MlpWeights::initial(
        2,
        &[128, 64, 32, 32],
        Activation::Softplus { beta: 20.0 },
        vec![0.0, 0.0],
        1.0,
        0,
    )
    .expect("valid weights");
    let f = MlpSdf::<2>::new(w).expect("2-D weights");
    let p = Vector2::new(0.3, -0.4);
    c.bench_function("mlp2d_value_gradient", |b| {
        b.iter(|| f.distance_and_gradient(black_box(&p)))
    });
    c.bench_function("mlp2d_value_gradient_hessian", |b| {
        b.iter(|| f.distance_gradient_hessian(black_box(&p)))
    });
    // Every instruction-set level this CPU runs, for comparison (the entries above use the
    // highest).
    let mut levels = c.benchmark_group("mlp2d_value_gradient_hessian_at");
    for isa in Isa::ALL.into_iter().filter(|isa| isa.supported()) {
        levels.bench_function(isa.name(), |b| {
            b.iter(|| f.evaluate_at::<true>(isa, black_box(&p)))
        });
    }
    levels.finish();
    let points: Vec<Vector2<f64>> = (0..10_000)
        .map(|i| {
            let t = i as f64;
            Vector2::new(
                (t * 0.618).fract() * 2.0 - 1.0,
                (t * 0.377).fract() * 2.0 - 1.0,
            )
        })
        .collect();
    let mut values = vec![0.0; points.len()];
    let mut gradients = vec![Vector2::zeros(); points.len()];
    let mut group = c.benchmark_group("mlp2d_batch");
    group.throughput(Throughput::Elements(points.len() as u64));
    group.bench_function("value_gradient_10k", |b| {
        b.iter(|| {
            f.distances_and_gradients_into(black_box(&points), &mut values, &mut gradients)
                .expect("equal lengths")
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
