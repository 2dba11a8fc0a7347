//! The SDF diffeomorphic transform (docs/method.md §3): a barrier-weighted flow of a distance
//! field's gradient is a diffeomorphism `ψ` that bends a contractive skill around obstacles.
//!
//! [`SdfFlow`] integrates `V = −b ∇Γ` ([`Barrier`]s: inverse (19), with an optional compact
//! support) with the Convex, Euler or RK4 solver and returns `ψ(y)` with the exact Jacobian of
//! the numerical map; [`SdfFlow::invert`] solves `ψ(y) = x` by Newton's method. [`Transformed`]
//! turns any base field into SDDC (26) or SDC (27), optionally with friction (28)-(29), as a
//! `fields::VectorField`; distances enter through `fields::ConfigDistanceField`, so the same
//! code serves a point robot and an articulated one.
//!
//! ```
//! use diffeo_flow::{FlowSolver, InverseBarrier, SdfFlow, Transformed, Change};
//! use fields::{Circle, LinearSystem, PointRobot, VectorField};
//! use nalgebra::{Matrix2, Vector2};
//!
//! // A circle of radius 0.5 at the origin, a skill converging to (2, 0).
//! let scene = PointRobot(Circle::new(Vector2::zeros(), 0.5).unwrap());
//! let flow = SdfFlow::new(scene, InverseBarrier::default(), FlowSolver::Convex);
//! let skill = LinearSystem::new(-Matrix2::identity(), Vector2::new(2.0, 0.0)).unwrap();
//! let sddc = Transformed { base: skill.clone(), flow, variant: Change::Sddc, friction: None };
//! // Right in front of the obstacle, heading at it: the modulated velocity is slowed down.
//! let y = Vector2::new(-0.8, 0.0);
//! let (fc, fm) = (skill.velocity(&y).unwrap(), sddc.velocity(&y).unwrap());
//! assert!(fm.x > 0.0 && fm.x < fc.x);
//! ```

mod avoidance;
mod barrier;
mod controller;
mod flow;
mod modulation;

pub use avoidance::{Avoidance, ModulatedSkill, Proposal, skill_and_distance};
pub use barrier::{Barrier, CompactSupport, DistanceJet, InverseBarrier, Product, Swept};
pub use controller::{
    ApproachFallback, Controller, ControllerConfig, Flags, Step, away_from_obstacle,
    away_from_obstacle_by, execute, out_along_normal,
};
pub use flow::{FlowResult, FlowSolver, Generator, SdfFlow};
pub use modulation::{Change, Evaluation, Friction, Transformed, solve_velocity};

#[cfg(test)]
mod tests;
