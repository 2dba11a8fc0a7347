//! The flow alone per solver, and one SDC / SDDC evaluation (circle primitive, linear skill).

use criterion::{Criterion, criterion_group, criterion_main};
use diffeo_flow::{Change, FlowSolver, InverseBarrier, SdfFlow, Transformed};
use fields::{Circle, LinearSystem, PointRobot, VectorField};
use nalgebra::{Matrix2, Vector2};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let scene = PointRobot(Circle::new(Vector2::zeros(), 0.5).expect("valid circle"));
    let y = Vector2::new(-1.2, 0.4);
    for (name, solver) in [
        ("flow_convex", FlowSolver::Convex),
        ("flow_euler10", FlowSolver::Euler { steps: 10 }),
        ("flow_rk4_10", FlowSolver::Rk4 { steps: 10 }),
    ] {
        let flow = SdfFlow::new(scene, InverseBarrier::default(), solver);
        c.bench_function(name, |b| b.iter(|| flow.flow(black_box(&y))));
    }
    let skill = LinearSystem::new(-Matrix2::identity(), Vector2::new(2.0, 0.0)).expect("stable");
    let flow = SdfFlow::new(scene, InverseBarrier::default(), FlowSolver::Convex);
    for (name, variant) in [
        ("sdc_convex_circle", Change::Sdc),
        ("sddc_convex_circle", Change::Sddc),
    ] {
        let field = Transformed {
            base: skill.clone(),
            flow,
            variant,
            friction: None,
        };
        c.bench_function(name, |b| b.iter(|| field.velocity(black_box(&y))));
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
