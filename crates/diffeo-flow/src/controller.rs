//! The execution step of Algorithm 2: from the current state to the next, with diagnostics and
//! a defined, finite answer in every degenerate case.

use fields::Matrix;
use fields::{ConfigDistanceField, FieldError, Vector, VectorField};
use nalgebra::{Const, DimMin};

use crate::barrier::Barrier;
use crate::flow::FlowSolver;
use crate::modulation::Transformed;

/// Conditions met during a step (a set; allocation-free).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Flags(u8);

impl Flags {
    /// The state was at or inside the barrier `Γ ≤ t_save`: the step pushed out along `∇Γ`.
    pub const INSIDE_BARRIER: Self = Self(1);
    /// The configured flow reached the barrier (fact 1): the step used the Convex map instead.
    pub const FLOW_REACHED_BARRIER: Self = Self(2);
    /// `∇Γ` vanished at the state.
    pub const ZERO_GRADIENT: Self = Self(4);
    /// The base velocity is zero (at the goal): the step holds the state.
    pub const AT_GOAL: Self = Self(8);
    /// `J_ψ` was singular or its condition number exceeded the limit.
    pub const ILL_CONDITIONED: Self = Self(16);

    const NAMES: [(Self, &'static str); 5] = [
        (Self::INSIDE_BARRIER, "inside_barrier"),
        (Self::FLOW_REACHED_BARRIER, "flow_reached_barrier"),
        (Self::ZERO_GRADIENT, "zero_gradient"),
        (Self::AT_GOAL, "at_goal"),
        (Self::ILL_CONDITIONED, "ill_conditioned"),
    ];

    /// Whether every flag of `other` is set.
    pub fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }

    /// Whether no flag is set.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    fn insert(&mut self, other: Self) {
        self.0 |= other.0;
    }

    /// The names of the set flags (for logs), in a fixed order.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        Self::NAMES
            .into_iter()
            .filter(move |(f, _)| self.contains(*f))
            .map(|(_, n)| n)
    }
}

/// Settings of the execution step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig {
    /// Control period (s); the step is one explicit Euler step of the modulated field.
    pub dt: f64,
    /// Condition number of `J_ψ` above which the step is flagged ill-conditioned.
    pub condition_limit: f64,
    /// Base speeds below this count as zero (at the goal).
    pub goal_speed: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            dt: 0.01,
            condition_limit: 1e8,
            goal_speed: 1e-12,
        }
    }
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step<const N: usize> {
    /// The next state.
    pub next: Vector<N>,
    /// The executed velocity.
    pub velocity: Vector<N>,
    /// The base velocity at the state.
    pub base_velocity: Vector<N>,
    /// `Γ` at the state.
    pub gamma: f64,
    /// `b` at the state (0 inside the barrier).
    pub barrier: f64,
    /// Generator evaluations of the flow.
    pub flow_evaluations: usize,
    /// 1-norm condition number `‖J_ψ‖₁ ‖J_ψ⁻¹‖₁` (∞ if singular or not computed).
    pub condition: f64,
    /// What happened.
    pub flags: Flags,
}

/// `‖J‖₁ ‖J⁻¹‖₁` (the inverse is formed for this diagnostic only; velocities use solves).
fn condition_1<const N: usize>(j: &Matrix<N>) -> f64
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    let norm1 = |m: &Matrix<N>| {
        (0..N)
            .map(|c| m.column(c).iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max)
    };
    match j.lu().try_inverse() {
        Some(inv) if inv.iter().all(|v| v.is_finite()) => norm1(j) * norm1(&inv),
        _ => f64::INFINITY,
    }
}

/// The execution step of a transformed skill.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Controller<const N: usize, F, G, B> {
    /// The modulated field (SDC or SDDC over its base).
    pub field: Transformed<N, F, G, B>,
    /// Settings.
    pub config: ControllerConfig,
}

impl<const N: usize, F, G, B> Controller<N, F, G, B>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
    F: VectorField<N> + Clone,
    G: ConfigDistanceField<N> + Clone,
    B: Barrier<N> + Clone,
{
    /// One control step from `q`. Fails only for a non-finite state or a failing base field;
    /// every other case is a finite, flagged step.
    pub fn step(&self, q: &Vector<N>) -> Result<Step<N>, FieldError> {
        if q.iter().any(|v| !v.is_finite()) {
            return Err(FieldError::NonFiniteInput);
        }
        let flow = &self.field.flow;
        let jet = flow.distance_jet(q)?;
        let base = self.field.base.velocity(q)?;
        let mut flags = Flags::default();
        let gn = jet.gradient.norm();
        if gn < 1e-12 {
            flags.insert(Flags::ZERO_GRADIENT);
        }
        let speed = base.norm();
        let finish = |velocity: Vector<N>, barrier, evaluations, condition, flags| Step {
            next: q + self.config.dt * velocity,
            velocity,
            base_velocity: base,
            gamma: jet.value,
            barrier,
            flow_evaluations: evaluations,
            condition,
            flags,
        };
        if jet.value <= flow.barrier.safety_distance() {
            // Inside the margin the method is undefined: leave along ∇Γ at the skill's speed.
            flags.insert(Flags::INSIDE_BARRIER);
            let v = if gn >= 1e-12 {
                (speed / gn) * jet.gradient
            } else {
                base
            };
            return Ok(finish(v, 0.0, 0, f64::INFINITY, flags));
        }
        if speed < self.config.goal_speed {
            flags.insert(Flags::AT_GOAL);
            return Ok(finish(Vector::<N>::zeros(), 0.0, 0, f64::INFINITY, flags));
        }
        let evaluation = match self.field.evaluate(q) {
            Err(FieldError::BarrierReached { .. }) => {
                flags.insert(Flags::FLOW_REACHED_BARRIER);
                let mut convex = self.field.clone();
                convex.flow.solver = FlowSolver::Convex;
                convex.evaluate(q)
            }
            other => other,
        };
        match evaluation {
            Ok(e) => {
                let condition = condition_1(&e.jacobian);
                if condition > self.config.condition_limit {
                    flags.insert(Flags::ILL_CONDITIONED);
                }
                let b = flow.generator(q, 0.0).map(|g| g.barrier).unwrap_or(0.0);
                Ok(finish(e.velocity, b, e.flow_evaluations, condition, flags))
            }
            Err(FieldError::Singular { .. } | FieldError::NonFiniteOutput { .. }) => {
                // No usable J_ψ⁻¹: keep the skill's velocity minus any approach to the obstacle.
                flags.insert(Flags::ILL_CONDITIONED);
                let n = if gn >= 1e-12 {
                    jet.gradient / gn
                } else {
                    Vector::<N>::zeros()
                };
                let v = base - base.dot(&n).min(0.0) * n;
                Ok(finish(v, 0.0, 0, f64::INFINITY, flags))
            }
            Err(e) => Err(e),
        }
    }
}
