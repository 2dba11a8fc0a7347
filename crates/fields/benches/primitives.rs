//! One distance-and-gradient query per primitive, and one RK4 3/8 step of a linear system.

use criterion::{Criterion, criterion_group, criterion_main};
use fields::{
    Arc, Circle, DistanceField, DistanceFieldHessian, LinearSystem, OdeSolver, Placed2, Rectangle,
    Rk4ThreeEighths, Triangle,
};
use nalgebra::{Matrix2, Vector2};
use std::hint::black_box;

fn primitives(c: &mut Criterion) {
    let p = Vector2::new(0.7, -0.4);
    let circle = Circle::new(Vector2::new(0.1, 0.2), 0.5).unwrap();
    let rect = Placed2::new(
        Rectangle::new(Vector2::zeros(), Vector2::new(0.4, 0.2)).unwrap(),
        Vector2::new(0.1, 0.0),
        0.3,
    );
    let tri = Triangle::new(
        Vector2::new(-0.5, -0.3),
        Vector2::new(0.5, -0.3),
        Vector2::new(0.0, 0.6),
    )
    .unwrap();
    let arc = Arc::new(Vector2::zeros(), 0.6, 0.1, 1.0, 1.2).unwrap();
    let mut g = c.benchmark_group("sdf_query");
    g.bench_function("circle", |b| {
        b.iter(|| circle.distance_and_gradient(black_box(&p)))
    });
    g.bench_function("rectangle_placed", |b| {
        b.iter(|| rect.distance_and_gradient(black_box(&p)))
    });
    g.bench_function("triangle", |b| {
        b.iter(|| tri.distance_and_gradient(black_box(&p)))
    });
    g.bench_function("arc", |b| {
        b.iter(|| arc.distance_and_gradient(black_box(&p)))
    });
    g.bench_function("arc_with_hessian", |b| {
        b.iter(|| arc.distance_gradient_hessian(black_box(&p)))
    });
    g.finish();
    let system = LinearSystem::new(Matrix2::new(-1.0, 0.5, -0.5, -1.0), Vector2::zeros()).unwrap();
    c.bench_function("rk4_38_step_linear", |b| {
        b.iter(|| Rk4ThreeEighths.step(&system, black_box(&p), 0.01))
    });
}

criterion_group!(benches, primitives);
criterion_main!(benches);
