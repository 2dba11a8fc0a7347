//! One velocity, and the velocity with its exact Jacobian, of a flow skill of the default
//! architecture in 2-D (LASA) and 7-D (joint space), at random weights.

use criterion::{Criterion, criterion_group, criterion_main};
use fields::{Vector, VectorField};
use skill_flow::{Architecture, FlowSkill, FlowWeights, LatentField, Normalisation};
use std::hint::black_box;

fn skill<const D: usize>() -> FlowSkill<D>
where
    nalgebra::Const<D>: nalgebra::DimMin<nalgebra::Const<D>, Output = nalgebra::Const<D>>,
{
    let norm = Normalisation {
        goal: vec![0.0; D],
        scale: 1.0,
        time_scale: 1.0,
    };
    let arch = Architecture {
        head_std: 0.3,
        ..Architecture::default()
    };
    let latent = LatentField {
        rate: 1.0,
        speed: 1.5,
        core: 0.1,
    };
    FlowSkill::new(&FlowWeights::initial(D, &arch, latent, norm, 1).unwrap()).unwrap()
}

fn bench(c: &mut Criterion) {
    let s2 = skill::<2>();
    let x2 = Vector::<2>::new(0.3, -0.7);
    c.bench_function("flow skill 2-D velocity", |b| {
        b.iter(|| s2.velocity(black_box(&x2)).unwrap())
    });
    c.bench_function("flow skill 2-D velocity and Jacobian", |b| {
        b.iter(|| s2.velocity_and_jacobian(black_box(&x2)).unwrap())
    });
    let s7 = skill::<7>();
    let x7 = Vector::<7>::from_fn(|i, _| 0.1 * i as f64 - 0.3);
    c.bench_function("flow skill 7-D velocity", |b| {
        b.iter(|| s7.velocity(black_box(&x7)).unwrap())
    });
    c.bench_function("flow skill 7-D velocity and Jacobian", |b| {
        b.iter(|| s7.velocity_and_jacobian(black_box(&x7)).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
