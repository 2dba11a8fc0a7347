//! The shared vocabulary of `sdt`: the traits every field, system, map and solver implements,
//! the exact primitive distance fields used as ground truth, fixed-step ODE solvers and the
//! trajectory type that ties rollouts, demonstrations and metrics together.
//!
//! Everything here is pure computation in `f64` with the state dimension as the one generic
//! parameter; nothing opens files, reads the environment or the clock. The other crates of the
//! workspace depend on this one and, as a rule, not on each other.
//!
//! ```
//! use fields::{Circle, DistanceField, LinearSystem, OdeSolver, Rk4ThreeEighths, IntegrateConfig};
//! use nalgebra::{Matrix2, Vector2};
//!
//! // An exact circle obstacle: negative inside, unit gradient outside.
//! let circle = Circle::new(Vector2::new(1.0, 0.0), 0.5).unwrap();
//! let (d, g) = circle.distance_and_gradient(&Vector2::new(2.0, 0.0));
//! assert!((d - 0.5).abs() < 1e-12 && (g - Vector2::new(1.0, 0.0)).norm() < 1e-12);
//!
//! // A contractive linear system, rolled out with the RK4 3/8 rule until it converges.
//! let system = LinearSystem::new(-Matrix2::identity(), Vector2::zeros()).unwrap();
//! let config = IntegrateConfig { dt: 0.01, max_steps: 10_000, stop_speed: Some(1e-6) };
//! let rollout = Rk4ThreeEighths.integrate(&system, &Vector2::new(1.0, 1.0), &config).unwrap();
//! assert!(rollout.stats.converged);
//! ```

mod cost;
mod error;
pub mod fast;
pub mod fd;
mod field;
mod linear;
mod normalisation;
mod ode;
mod primitives2d;
mod primitives3d;
pub mod simd;
#[cfg(feature = "proptest")]
pub mod testing;
mod trajectory;

/// A state or point of dimension `D`.
pub type Vector<const D: usize> = nalgebra::SVector<f64, D>;
/// A `D × D` matrix (Jacobians, Hessians, metrics).
pub type Matrix<const D: usize> = nalgebra::SMatrix<f64, D, D>;

/// `‖(a, b)‖`: the plain formula where it neither overflows nor underflows (so ordinary points
/// keep their bits), `hypot` beyond, saturating at `f64::MAX`: a primitive's distance is finite
/// wherever its point is.
pub(crate) fn length(a: f64, b: f64) -> f64 {
    let plain = (a * a + b * b).sqrt();
    if plain.is_finite() && plain > 1e-150 {
        plain
    } else {
        a.hypot(b).min(f64::MAX)
    }
}

/// `(a, b) / ‖(a, b)‖` for the `d` that [`length`] returned: the plain quotient, unless the
/// length saturated (then from the scaled vector).
pub(crate) fn unit(a: f64, b: f64, d: f64) -> nalgebra::Vector2<f64> {
    if d < f64::MAX {
        nalgebra::Vector2::new(a / d, b / d)
    } else {
        let m = a.abs().max(b.abs());
        let (x, y) = (a / m, b / m);
        let l = x.hypot(y);
        nalgebra::Vector2::new(x / l, y / l)
    }
}

pub use cost::FlopCount;
pub use error::{FieldError, GeometryError, IntegrationError};
pub use field::{
    ConfigDistanceField, ContractiveSystem, Diffeomorphism, DistanceField, DistanceFieldHessian,
    KnownAt, Modulated, Modulation, PointRobot, Pullback, Scaled, Union, VectorField, solve,
};
pub use linear::LinearSystem;
pub use normalisation::{Normalisation, goal_and_scale};
pub use ode::{
    Euler, FixedStep, IntegrateConfig, OdeSolver, Rk4, Rk4ThreeEighths, Rollout, RolloutStats,
};
pub use primitives2d::{Arc, Circle, Placed2, Rectangle, Shape2, Triangle};
pub use primitives3d::{Capsule, Cuboid, Cylinder, Sphere, length_and_unit};
pub use trajectory::{Samples, Trajectory, TrajectoryError};
