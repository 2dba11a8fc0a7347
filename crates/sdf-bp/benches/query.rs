//! One query of a fitted Bernstein field (value + gradient, and with the Hessian), 2-D n = 8
//! and 3-D n = 14 (there also the value alone, and its kernel at each instruction-set level),
//! plus batched throughput.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fields::{DistanceField, DistanceFieldHessian};
use nalgebra::{Vector2, Vector3};
use sdf_bp::BernsteinSdf;
use std::hint::black_box;

fn weights(m: usize) -> Vec<f64> {
    (0..m)
        .map(|i| ((i as f64 * 12.9898).sin() * 43_758.545).fract())
        .collect()
}

fn bench(c: &mut Criterion) {
    let f2 = BernsteinSdf::new(
        8,
        Vector2::new(-1.0, -1.0),
        Vector2::new(1.0, 1.0),
        weights(64),
    )
    .expect("valid field");
    let p2 = Vector2::new(0.3, -0.4);
    c.bench_function("bp2d_n8_value_gradient", |b| {
        b.iter(|| f2.distance_and_gradient(black_box(&p2)))
    });
    c.bench_function("bp2d_n8_value_gradient_hessian", |b| {
        b.iter(|| f2.distance_gradient_hessian(black_box(&p2)))
    });
    let f3 = BernsteinSdf::new(
        14,
        Vector3::new(-1.0, -1.0, -1.0),
        Vector3::new(1.0, 1.0, 1.0),
        weights(14 * 14 * 14),
    )
    .expect("valid field");
    let p3 = Vector3::new(0.3, -0.4, 0.1);
    c.bench_function("bp3d_n14_value", |b| b.iter(|| f3.distance(black_box(&p3))));
    // The value's kernel at each instruction-set level (decision 0025).
    for isa in fields::simd::Isa::ALL {
        c.bench_function(&format!("bp3d_n14_value_at/{}", isa.name()), |b| {
            b.iter(|| f3.distance_at(isa, black_box(&p3)))
        });
    }
    c.bench_function("bp3d_n14_value_gradient", |b| {
        b.iter(|| f3.distance_and_gradient(black_box(&p3)))
    });
    c.bench_function("bp3d_n14_value_gradient_hessian", |b| {
        b.iter(|| f3.distance_gradient_hessian(black_box(&p3)))
    });
    let points: Vec<Vector2<f64>> = (0..10_000)
        .map(|i| {
            Vector2::new(
                ((i as f64) * 0.618).fract() * 2.4 - 1.2,
                ((i as f64) * 0.377).fract() * 2.4 - 1.2,
            )
        })
        .collect();
    let mut values = vec![0.0; points.len()];
    let mut gradients = vec![Vector2::zeros(); points.len()];
    let mut group = c.benchmark_group("bp2d_n8_batch");
    group.throughput(Throughput::Elements(points.len() as u64));
    group.bench_function("value_gradient_10k", |b| {
        b.iter(|| {
            f2.distances_and_gradients_into(black_box(&points), &mut values, &mut gradients)
                .expect("equal lengths")
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
