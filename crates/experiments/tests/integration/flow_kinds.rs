//! The SDF diffeomorphic transform over every distance-field kind: `J_ψ` against finite
//! differences and `ψ⁻¹(ψ(y)) = y` for each solver with a Bernstein field (fitted to the arc)
//! and a smooth network field, both placed by a rigid motion and a uniform scale.

use diffeo_flow::{FlowSolver, InverseBarrier, SdfFlow};
use experiments::sdf_fit::{BpSettings, fit_bp};
use fields::{DistanceFieldHessian, Matrix, Placed2, PointRobot, Scaled, Vector, fd};
use nalgebra::Vector2;
use scenario::obstacles::{ObstacleKind, training_grid};
use sdf_mlp::{Activation, MlpSdf, MlpWeights};

const SOLVERS: [FlowSolver; 3] = [
    FlowSolver::Convex,
    FlowSolver::Euler { steps: 8 },
    FlowSolver::Rk4 { steps: 8 },
];

fn check<F: DistanceFieldHessian<2>>(field: &F, points: &[Vector<2>]) {
    for solver in SOLVERS {
        let flow = SdfFlow::new(PointRobot(field), InverseBarrier::default(), solver);
        for y in points {
            let r = flow.flow(y).unwrap();
            let j_fd: Matrix<2> = fd::jacobian(|p| flow.flow(p).unwrap().point, y, 1e-6);
            let tol = 1e-5 * (1.0 + r.jacobian.norm());
            assert!((r.jacobian - j_fd).norm() < tol, "{solver:?} at {y}");
            let back = flow.invert(&r.point).unwrap();
            assert!((back - y).norm() < 1e-8, "{solver:?}: inverse at {y}");
        }
    }
}

fn points() -> Vec<Vector<2>> {
    // Around an obstacle of size 2 centred at (3, −1), at 1 to 3 sizes away.
    (0..12)
        .map(|k| {
            let a = k as f64 * 0.52;
            Vector2::new(3.0, -1.0) + (2.2 + 0.3 * (k % 4) as f64) * Vector2::new(a.cos(), a.sin())
        })
        .collect()
}

#[test]
fn bernstein_fields_give_exact_flow_jacobians_and_inverses() {
    let arc = ObstacleKind::Arc.shape();
    let settings = BpSettings::default();
    let (field, _, _) = fit_bp(&settings, &training_grid(&arc, 120)).unwrap();
    let placed = Placed2::new(Scaled { field, scale: 2.0 }, Vector2::new(3.0, -1.0), 0.4);
    check(&placed, &points());
}

#[test]
fn network_fields_give_exact_flow_jacobians_and_inverses() {
    // A smooth network with a positive output offset stands in for a trained one: the test is
    // about the derivatives, which do not depend on what the weights learned.
    let mut w = MlpWeights::initial(
        2,
        &[32, 16],
        Activation::Softplus { beta: 5.0 },
        vec![0.0; 2],
        1.0,
        3,
    )
    .unwrap();
    let last = w.layers.len() - 1;
    w.layers[last].bias[0] += 1.0;
    let net = MlpSdf::<2>::new(w).unwrap();
    let placed = Placed2::new(
        Scaled {
            field: net.clone(),
            scale: 2.0,
        },
        Vector2::new(3.0, -1.0),
        -0.3,
    );
    let pts: Vec<_> = points()
        .into_iter()
        .filter(|p| fields::DistanceField::distance(&placed, p) > 0.6)
        .collect();
    assert!(pts.len() >= 4, "enough points outside the barrier");
    check(&placed, &pts);
}
