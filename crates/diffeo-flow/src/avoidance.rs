//! What the execution step drives: any method of bending a skill around obstacles, in any
//! dimension. A method proposes a velocity with the values the step checks; the step
//! ([`crate::execute`]) owns the fallbacks, so every method shares them.

use fields::{ConfigDistanceField, FieldError, Matrix, Modulation, Vector, VectorField};
use nalgebra::{Const, DimMin};

use crate::barrier::Barrier;
use crate::flow::FlowSolver;
use crate::modulation::Transformed;

/// A method's answer at a state, before the execution step's checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Proposal<const N: usize> {
    /// The method's velocity.
    pub velocity: Vector<N>,
    /// The skill's velocity at the state, `f_c(y)` (for SDC without the base at the state:
    /// `f_c(ψ(y))`, see [`crate::ControllerConfig::base_at_state`]).
    pub base_velocity: Vector<N>,
    /// Whether [`Self::base_velocity`] is the skill's velocity at the state, so that a
    /// fallback can reuse it with `Γ` and `∇Γ` instead of evaluating the skill and the
    /// distance again ([`Avoidance::fallback_parts`]).
    pub base_is_at_state: bool,
    /// `Γ` at the state.
    pub gamma: f64,
    /// `∇Γ` at the state.
    pub gradient: Vector<N>,
    /// `b` at the state (0 for methods without a barrier).
    pub barrier: f64,
    /// Generator evaluations of the flow (0 for methods without one, or that do not count).
    pub flow_evaluations: usize,
    /// `J_ψ`, for methods whose velocity is a solve with it: the step refuses a folded or
    /// ill-conditioned one.
    pub jacobian: Option<Matrix<N>>,
}

impl<const N: usize> Proposal<N> {
    /// The proposal of a method with neither a barrier nor a flow to report (a modulation,
    /// or a method that keeps them to itself): its velocity, the skill's velocity and the
    /// distance at `q`.
    pub fn without_flow<G: ConfigDistanceField<N>>(
        velocity: Vector<N>,
        base_velocity: Vector<N>,
        distance: &G,
        q: &Vector<N>,
    ) -> Self {
        let (gamma, gradient) = distance.distance_and_grad_q(q);
        Self {
            velocity,
            base_velocity,
            base_is_at_state: true,
            gamma,
            gradient,
            barrier: 0.0,
            flow_evaluations: 0,
            jacobian: None,
        }
    }
}

/// [`Avoidance::fallback_parts`] of a method over the skill `base` and `distance`: the skill's
/// velocity at `q` with `Γ(q)` and `∇Γ(q)`.
pub fn skill_and_distance<const N: usize, F: VectorField<N>, G: ConfigDistanceField<N>>(
    base: &F,
    distance: &G,
    q: &Vector<N>,
) -> Result<(Vector<N>, f64, Vector<N>), FieldError> {
    let (gamma, gradient) = distance.distance_and_grad_q(q);
    Ok((base.velocity(q)?, gamma, gradient))
}

/// A way of bending a skill around obstacles that the execution step can drive.
///
/// Errors are the method's own: `InsideObstacle` (undefined at the state),
/// `BarrierReached` (its flow reached the barrier), `Singular` or `NonFiniteOutput` (no usable
/// solve); the step turns each into a defined fallback. Any other error stops the step.
pub trait Avoidance<const N: usize> {
    /// The proposal at `q`. `convex`: integrate the flow with the one-step Convex map instead
    /// of the configured solver (the step's retry after `BarrierReached`; methods without a
    /// flow ignore it). `base_at_state`: whether `base_velocity` must be `f_c(q)` where the
    /// velocity does not need it (SDC).
    fn propose(
        &self,
        q: &Vector<N>,
        convex: bool,
        base_at_state: bool,
    ) -> Result<Proposal<N>, FieldError>;

    /// The skill's velocity at `q` with `Γ(q)` and `∇Γ(q)`, for the fallbacks.
    fn fallback_parts(&self, q: &Vector<N>) -> Result<(Vector<N>, f64, Vector<N>), FieldError>;

    /// Whether the step holds the state where the skill's velocity vanishes (the goal).
    /// SDC and SDDC do (their solve with `J_ψ` would turn rounding into motion); the
    /// baselines keep their own velocity there (ARPF's repulsion does not vanish at the goal).
    fn holds_at_goal(&self) -> bool {
        true
    }

    /// The share of the approach to the obstacle that the tapered fallback removes at
    /// distance `gamma` ([`crate::ApproachFallback::Tapered`]): the barrier's
    /// [`Barrier::active_share`] for the methods with one; 1 (all of it) by default.
    fn approach_share(&self, _gamma: f64) -> f64 {
        1.0
    }
}

impl<const N: usize, T: Avoidance<N> + ?Sized> Avoidance<N> for &T {
    fn propose(
        &self,
        q: &Vector<N>,
        convex: bool,
        base_at_state: bool,
    ) -> Result<Proposal<N>, FieldError> {
        (**self).propose(q, convex, base_at_state)
    }
    fn fallback_parts(&self, q: &Vector<N>) -> Result<(Vector<N>, f64, Vector<N>), FieldError> {
        (**self).fallback_parts(q)
    }
    fn holds_at_goal(&self) -> bool {
        (**self).holds_at_goal()
    }
    fn approach_share(&self, gamma: f64) -> f64 {
        (**self).approach_share(gamma)
    }
}

impl<const N: usize, F, G, B> Avoidance<N> for Transformed<N, F, G, B>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
    F: VectorField<N>,
    G: ConfigDistanceField<N>,
    B: Barrier<N>,
{
    fn propose(
        &self,
        q: &Vector<N>,
        convex: bool,
        base_at_state: bool,
    ) -> Result<Proposal<N>, FieldError> {
        let solver = if convex {
            FlowSolver::Convex
        } else {
            self.flow.solver
        };
        let e = self.evaluate_parts(q, solver, base_at_state)?;
        Ok(Proposal {
            velocity: e.velocity,
            base_velocity: e.base_at_state.unwrap_or(e.base_velocity),
            base_is_at_state: e.base_at_state.is_some(),
            gamma: e.distance.value,
            gradient: e.distance.gradient,
            barrier: e.barrier,
            flow_evaluations: e.flow_evaluations,
            jacobian: Some(e.jacobian),
        })
    }

    fn fallback_parts(&self, q: &Vector<N>) -> Result<(Vector<N>, f64, Vector<N>), FieldError> {
        let jet = self.flow.distance_jet(q)?;
        Ok((self.base.velocity(q)?, jet.value, jet.gradient))
    }

    fn approach_share(&self, gamma: f64) -> f64 {
        self.flow.barrier.active_share(gamma)
    }
}

/// A skill bent by a velocity modulation (`fields::Modulation`: the modulation matrix, the
/// repulsive potential, …), with the distance the fallbacks steer by.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModulatedSkill<F, M, G> {
    /// The skill `f_c`.
    pub base: F,
    /// The modulation `M(q, f_c(q))`.
    pub modulation: M,
    /// The obstacles' distance (for `Γ`, `∇Γ` and the fallbacks).
    pub distance: G,
}

impl<const N: usize, F, M, G> VectorField<N> for ModulatedSkill<F, M, G>
where
    F: VectorField<N>,
    M: Modulation<N>,
{
    fn velocity(&self, q: &Vector<N>) -> Result<Vector<N>, FieldError> {
        let f = self.base.velocity(q)?;
        self.modulation.modulate(q, &f)
    }
}

impl<const N: usize, F, M, G> Avoidance<N> for ModulatedSkill<F, M, G>
where
    F: VectorField<N>,
    M: Modulation<N>,
    G: ConfigDistanceField<N>,
{
    fn propose(
        &self,
        q: &Vector<N>,
        _convex: bool,
        _base_at_state: bool,
    ) -> Result<Proposal<N>, FieldError> {
        let base_velocity = self.base.velocity(q)?;
        let velocity = self.modulation.modulate(q, &base_velocity)?;
        Ok(Proposal::without_flow(
            velocity,
            base_velocity,
            &self.distance,
            q,
        ))
    }

    fn fallback_parts(&self, q: &Vector<N>) -> Result<(Vector<N>, f64, Vector<N>), FieldError> {
        skill_and_distance(&self.base, &self.distance, q)
    }

    fn holds_at_goal(&self) -> bool {
        false
    }
}
