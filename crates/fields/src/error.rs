//! Typed errors of the shared vocabulary.

use crate::trajectory::Trajectory;

/// Why evaluating a field, a map or a modulation at a state did not give a usable value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FieldError {
    /// The state handed in contains NaN or an infinity.
    #[error("the state contains a non-finite value")]
    NonFiniteInput,
    /// The computation produced NaN or an infinity (named by `what`).
    #[error("{what} is not finite")]
    NonFiniteOutput {
        /// Which quantity was not finite.
        what: &'static str,
    },
    /// A linear system that had to be solved is singular or numerically close to it.
    #[error("{what} is singular")]
    Singular {
        /// Which matrix was singular.
        what: &'static str,
    },
    /// The state lies inside an obstacle (or inside its safety margin), where the method is
    /// not defined.
    #[error("the state is inside the obstacle margin (distance {distance})")]
    InsideObstacle {
        /// The signed distance at the state.
        distance: f64,
    },
    /// A flow reached its barrier before the end of its horizon.
    #[error("the flow reached the barrier at flow time {time} (distance {distance})")]
    BarrierReached {
        /// Signed distance where the flow stopped.
        distance: f64,
        /// Flow time at which it stopped.
        time: f64,
    },
    /// An iterative solve (such as inverting a map by Newton's method) did not converge.
    #[error("{what} did not converge (residual {residual})")]
    NotConverged {
        /// Which solve.
        what: &'static str,
        /// The last residual norm.
        residual: f64,
    },
    /// Two inputs that must have the same length do not.
    #[error("length mismatch: expected {expected}, found {found}")]
    LengthMismatch {
        /// The required length.
        expected: usize,
        /// The length handed in.
        found: usize,
    },
    /// More items than a fixed-capacity computation holds.
    #[error("{what}: {found} given, at most {max} supported")]
    TooMany {
        /// What was counted.
        what: &'static str,
        /// How many were given.
        found: usize,
        /// The capacity.
        max: usize,
    },
}

/// A primitive shape was given parameters that do not describe a shape.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GeometryError {
    /// A parameter is out of its allowed range (or not finite).
    #[error("invalid {shape} parameter `{name}` = {value}: {requirement}")]
    InvalidParameter {
        /// The shape being built.
        shape: &'static str,
        /// The parameter's name.
        name: &'static str,
        /// The value handed in.
        value: f64,
        /// What the value must satisfy.
        requirement: &'static str,
    },
}

/// Integrating an ODE failed; where the failure happened inside a rollout, the part integrated
/// so far is kept.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IntegrationError {
    /// The integration settings are unusable (named by the message).
    #[error("invalid integration config: {0}")]
    InvalidConfig(&'static str),
    /// The start state contains a non-finite value.
    #[error("the start state is not finite")]
    NonFiniteStart,
    /// The field failed at some step.
    #[error("the field failed at step {step} (t = {time}): {source}")]
    Field {
        /// Index of the step that failed.
        step: usize,
        /// Time at the start of that step.
        time: f64,
        /// What the field reported.
        source: FieldError,
        /// The trajectory up to the last good state.
        partial: Box<Trajectory>,
    },
}
