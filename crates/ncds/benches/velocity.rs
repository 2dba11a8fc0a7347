//! One velocity evaluation and one exact Jacobian of an NCDS with the paper's network
//! (2 × 100 tanh, D = 2) and 8 Gauss–Legendre nodes.

use criterion::{Criterion, criterion_group, criterion_main};
use fields::VectorField;
use fields::simd::Isa;
use nalgebra::Vector2;
use ncds::{Ncds, NcdsWeights, Normalisation};
use std::hint::black_box;

fn velocity(c: &mut Criterion) {
    let norm = Normalisation {
        goal: vec![0.0, 0.0],
        scale: 45.0,
        time_scale: 0.0058,
    };
    let w = NcdsWeights::initial(2, &[100, 100], 8, 1e-3, norm, 1).unwrap();
    let m = Ncds::<2>::new(&w).unwrap();
    let x = Vector2::new(-20.0, 7.0);
    c.bench_function("ncds_velocity_d2_h100x2_k8", |b| {
        b.iter(|| m.velocity(black_box(&x)))
    });
    c.bench_function("ncds_jacobian_d2_h100x2_k8", |b| {
        b.iter(|| m.jacobian(black_box(&x)))
    });
    // Every instruction-set level this CPU runs, for comparison (the entries above use the
    // highest).
    let q = m.normalise(&x);
    let mut levels = c.benchmark_group("ncds_velocity_d2_h100x2_k8_at");
    for isa in Isa::ALL.into_iter().filter(|isa| isa.supported()) {
        levels.bench_function(isa.name(), |b| {
            b.iter(|| m.velocity_normalised_at(isa, black_box(&q)))
        });
        levels.bench_function(format!("{}_jacobian", isa.name()), |b| {
            b.iter(|| m.velocity_and_jacobian_normalised_at(isa, black_box(&q)))
        });
    }
    levels.finish();
    let (tanh_in, mut out) = (
        (0..1600)
            .map(|i| (i as f64 - 800.0) / 200.0)
            .collect::<Vec<_>>(),
        vec![0.0; 1600],
    );
    c.bench_function("std_tanh_1600", |b| {
        b.iter(|| {
            for (o, v) in out.iter_mut().zip(black_box(&tanh_in)) {
                *o = v.tanh();
            }
        })
    });
}

criterion_group!(benches, velocity);
criterion_main!(benches);
