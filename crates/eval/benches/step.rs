//! One SDC step (Convex solver) over each distance-field kind: the exact circle, a Bernstein
//! field fitted to the circle (n = 8) and the hourglass network (softplus), all placed and
//! scaled as in a scene.

use criterion::{Criterion, criterion_group, criterion_main};
use diffeo_flow::{FlowSolver, InverseBarrier, SdfFlow, Transformed, Variant};
use eval::obstacles::{ObstacleKind, training_grid};
use eval::sdf_fit::{BpSettings, fit_bp};
use fields::{DistanceFieldHessian, LinearSystem, Placed2, PointRobot, Scaled, VectorField};
use nalgebra::{Matrix2, Vector2};
use sdf_mlp::{Activation, MlpSdf, MlpWeights};
use std::hint::black_box;

fn step<F: DistanceFieldHessian<2>>(c: &mut Criterion, name: &str, field: F) {
    let placed = Placed2::new(Scaled { field, scale: 1.0 }, Vector2::new(0.2, 0.1), 0.3);
    let flow = SdfFlow::new(
        PointRobot(placed),
        InverseBarrier::default(),
        FlowSolver::Convex,
    );
    let skill = LinearSystem::new(-Matrix2::identity(), Vector2::new(2.0, 0.0)).expect("stable");
    let sdc = Transformed {
        base: skill,
        flow,
        variant: Variant::Sdc,
        friction: None,
    };
    let y = Vector2::new(-1.2, 0.4);
    c.bench_function(name, |b| b.iter(|| sdc.velocity(black_box(&y))));
}

fn bench(c: &mut Criterion) {
    let circle = ObstacleKind::Circle.shape();
    step(c, "sdc_step_gp_circle", circle);
    let (bp, _, _) = fit_bp(&BpSettings::default(), &training_grid(&circle, 200)).expect("fit");
    step(c, "sdc_step_bp_n8", bp);
    let w = MlpWeights::initial(
        2,
        &[128, 64, 32, 32],
        Activation::Softplus { beta: 100.0 },
        vec![0.0, 0.0],
        1.0,
        0,
    )
    .expect("valid weights");
    step(c, "sdc_step_mlp", MlpSdf::<2>::new(w).expect("2-D"));
}

criterion_group!(benches, bench);
criterion_main!(benches);
