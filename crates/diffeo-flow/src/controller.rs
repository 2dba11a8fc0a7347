//! The execution step of Algorithm 2: from the current state to the next, with diagnostics and
//! a defined, finite answer in every degenerate case.

use fields::Matrix;
use fields::{ConfigDistanceField, FieldError, Vector, VectorField};
use nalgebra::{Const, DimMin};

use crate::avoidance::Avoidance;
use crate::barrier::Barrier;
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
    /// `J_ψ` was singular or its condition number exceeded the limit: the step used the skill's
    /// velocity minus its approach to the obstacle.
    pub const ILL_CONDITIONED: Self = Self(16);
    /// `det J_ψ ≤ 0`: the numerical map folds here (not a local diffeomorphism, decision 0008);
    /// handled like `ILL_CONDITIONED`.
    pub const FOLDED: Self = Self(32);
    /// The executed speed exceeded the controller's speed limit and was scaled down to it.
    pub const SATURATED: Self = Self(64);

    const NAMES: [(Self, &'static str); 7] = [
        (Self::INSIDE_BARRIER, "inside_barrier"),
        (Self::FLOW_REACHED_BARRIER, "flow_reached_barrier"),
        (Self::ZERO_GRADIENT, "zero_gradient"),
        (Self::AT_GOAL, "at_goal"),
        (Self::ILL_CONDITIONED, "ill_conditioned"),
        (Self::FOLDED, "folded"),
        (Self::SATURATED, "saturated"),
    ];

    /// This set with the flags of `other` added.
    #[must_use]
    pub fn with(mut self, other: Self) -> Self {
        self.insert(other);
        self
    }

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
    /// Condition number (1-norm) of `J_ψ` above which the modulated velocity is not used (the
    /// step falls back to the skill minus its approach, flagged ill-conditioned). About the
    /// largest speed-up of the skill the step may execute.
    pub condition_limit: f64,
    /// Base speeds below this count as zero (at the goal).
    pub goal_speed: f64,
    /// Largest executed speed (the actuators' limit, the same for every method); faster steps
    /// keep their direction at this speed, flagged saturated. `None`: no limit.
    pub speed_limit: Option<f64>,
    /// Whether an SDC step also evaluates the base at the state, `f_c(y)`, for
    /// [`Step::base_velocity`] (logs, metrics). `false` saves one base evaluation per SDC step
    /// (its velocity needs `f_c(ψ(y))` only): `Step::base_velocity` is then `f_c(ψ(y))` and the
    /// at-goal test applies to it, i.e. at SDC's own equilibrium `ψ⁻¹(goal)`. SDDC and friction
    /// need `f_c(y)` anyway.
    pub base_at_state: bool,
    /// How much of the skill's approach to the obstacle the ill-conditioned fallback removes.
    pub fallback: ApproachFallback,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            dt: 0.01,
            condition_limit: 1e3,
            goal_speed: 1e-12,
            speed_limit: None,
            base_at_state: true,
            fallback: ApproachFallback::Removed,
        }
    }
}

/// What the fallback of a step without a usable `J_ψ` (flagged `ILL_CONDITIONED`) keeps of the
/// skill's velocity `f` toward the obstacle, with `n` the unit normal `∇Γ/‖∇Γ‖`
/// (decisions 0008 and 0024).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ApproachFallback {
    /// `f − min(f·n, 0) n`: none of the approach, wherever the step falls back.
    #[default]
    Removed,
    /// `f − s(Γ) min(f·n, 0) n` with `s` the method's [`Avoidance::approach_share`] (the
    /// barrier's [`crate::Barrier::active_share`]): all of the approach is removed where the
    /// barrier is whole and none where its compact support has cut it off, so the fallback
    /// meets the skill at the support's end instead of stopping the approach there. Without
    /// a support `s = 1` and this is [`Self::Removed`].
    Tapered,
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step<const N: usize> {
    /// The next state.
    pub next: Vector<N>,
    /// The executed velocity.
    pub velocity: Vector<N>,
    /// The base velocity at the state, `f_c(y)` (for SDC with
    /// [`ControllerConfig::base_at_state`] off: `f_c(ψ(y))`).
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

/// The fallback where no usable `J_ψ` exists: the skill's velocity without its component into
/// the obstacle (`n` the unit normal `∇Γ/‖∇Γ‖`, or 0 where undefined).
pub fn away_from_obstacle<const N: usize>(base: Vector<N>, n: Vector<N>) -> Vector<N> {
    away_from_obstacle_by(base, n, 1.0)
}

/// [`away_from_obstacle`] removing only the share `share ∈ [0, 1]` of the approach (the tapered
/// fallback, [`ApproachFallback::Tapered`]); motion away from the obstacle is kept whole.
pub fn away_from_obstacle_by<const N: usize>(
    base: Vector<N>,
    n: Vector<N>,
    share: f64,
) -> Vector<N> {
    base - (share.clamp(0.0, 1.0) * base.dot(&n).min(0.0)) * n
}

/// The fallback inside the margin: out along the unit normal at the skill's speed (the skill's
/// velocity itself where the normal is undefined, `n = 0`).
pub fn out_along_normal<const N: usize>(base: Vector<N>, n: Vector<N>) -> Vector<N> {
    if n == Vector::<N>::zeros() {
        base
    } else {
        base.norm() * n
    }
}

/// The execution step of a transformed skill (SDC or SDDC): [`execute`] over its field.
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
    F: VectorField<N>,
    G: ConfigDistanceField<N>,
    B: Barrier<N>,
{
    /// One control step from `q`. Fails only for a non-finite state or a failing base field;
    /// every other case is a finite, flagged step.
    pub fn step(&self, q: &Vector<N>) -> Result<Step<N>, FieldError> {
        execute(&self.field, &self.config, q)
    }
}

impl ControllerConfig {
    /// `step` within [`ControllerConfig::speed_limit`]: a faster velocity keeps its direction
    /// at the limit, the next state follows from it, and the step is flagged saturated.
    pub fn limit_speed<const N: usize>(&self, q: &Vector<N>, mut step: Step<N>) -> Step<N> {
        if let Some(limit) = self.speed_limit {
            let speed = step.velocity.norm();
            if speed > limit {
                step.velocity *= limit / speed;
                step.next = q + self.dt * step.velocity;
                step.flags.insert(Flags::SATURATED);
            }
        }
        step
    }
}

/// The execution step of Algorithm 2 for any method, in any dimension: one explicit Euler
/// step of the method's velocity, with the same defined answer in every degenerate case
/// (decision 0008):
/// - a non-finite state: `NonFiniteInput` (the only error besides a failing skill);
/// - the flow reached the barrier: the method again with the Convex map, flagged;
/// - inside the margin (or the Convex map reaches the barrier too): out along `∇Γ` at the
///   skill's speed, flagged `INSIDE_BARRIER`;
/// - no usable solve, a folded `J_ψ` or one whose condition number exceeds the limit: the
///   skill's velocity without its approach to the obstacle, flagged `ILL_CONDITIONED`;
/// - the skill at rest (for the methods that hold there): no motion, flagged `AT_GOAL`;
/// - `∇Γ = 0`: flagged `ZERO_GRADIENT` (the fallbacks then use the skill's velocity);
/// - faster than the speed limit: scaled down to it, flagged `SATURATED`.
pub fn execute<const N: usize, M: Avoidance<N>>(
    method: &M,
    config: &ControllerConfig,
    q: &Vector<N>,
) -> Result<Step<N>, FieldError>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    Ok(config.limit_speed(q, execute_unlimited(method, config, q)?))
}

fn execute_unlimited<const N: usize, M: Avoidance<N>>(
    method: &M,
    config: &ControllerConfig,
    q: &Vector<N>,
) -> Result<Step<N>, FieldError>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    if q.iter().any(|v| !v.is_finite()) {
        return Err(FieldError::NonFiniteInput);
    }
    let mut flags = Flags::default();
    // The ill-conditioned fallback's velocity, wherever the step falls back to it.
    let approach = |b, n, g| without_approach(method, config, b, n, g);
    let with_base = config.base_at_state;
    let proposal = match method.propose(q, false, with_base) {
        Err(FieldError::BarrierReached { .. }) => {
            flags.insert(Flags::FLOW_REACHED_BARRIER);
            method.propose(q, true, with_base)
        }
        other => other,
    };
    let p = match proposal {
        Ok(p) => p,
        Err(FieldError::InsideObstacle { .. } | FieldError::BarrierReached { .. }) => {
            // Inside the margin the method is undefined: leave along ∇Γ at the skill's speed.
            flags.insert(Flags::INSIDE_BARRIER);
            return fallback(method, config, q, flags, |b, n, _| out_along_normal(b, n));
        }
        Err(FieldError::Singular { .. } | FieldError::NonFiniteOutput { .. }) => {
            // No usable solve: keep the skill's velocity minus any approach to the obstacle.
            flags.insert(Flags::ILL_CONDITIONED);
            return fallback(method, config, q, flags, approach);
        }
        Err(e) => return Err(e),
    };
    if p.gradient.norm() < 1e-12 {
        flags.insert(Flags::ZERO_GRADIENT);
    }
    let (velocity, condition) =
        if method.holds_at_goal() && p.base_velocity.norm() < config.goal_speed {
            flags.insert(Flags::AT_GOAL);
            (Vector::<N>::zeros(), f64::INFINITY)
        } else if let Some(jacobian) = &p.jacobian {
            let condition = condition_1(jacobian);
            let folded = jacobian.determinant() <= 0.0;
            if folded || condition > config.condition_limit {
                flags.insert(Flags::ILL_CONDITIONED);
                if folded {
                    flags.insert(Flags::FOLDED);
                }
                // The proposal holds the skill and the distance at the state where it can:
                // evaluating them again (a second search of the cloud) would give the same.
                let mut step = if p.base_is_at_state {
                    fallback_from(
                        config,
                        q,
                        flags,
                        (p.base_velocity, p.gamma, p.gradient),
                        approach,
                    )
                } else {
                    fallback(method, config, q, flags, approach)?
                };
                step.condition = condition;
                step.barrier = p.barrier;
                step.flow_evaluations = p.flow_evaluations;
                return Ok(step);
            }
            (p.velocity, condition)
        } else {
            (p.velocity, f64::INFINITY)
        };
    Ok(Step {
        next: q + config.dt * velocity,
        velocity,
        base_velocity: p.base_velocity,
        gamma: p.gamma,
        barrier: p.barrier,
        flow_evaluations: p.flow_evaluations,
        condition,
        flags,
    })
}

/// The ill-conditioned fallback's velocity by the configured [`ApproachFallback`].
fn without_approach<const N: usize, M: Avoidance<N>>(
    method: &M,
    config: &ControllerConfig,
    base: Vector<N>,
    n: Vector<N>,
    gamma: f64,
) -> Vector<N> {
    match config.fallback {
        ApproachFallback::Removed => away_from_obstacle(base, n),
        ApproachFallback::Tapered => away_from_obstacle_by(base, n, method.approach_share(gamma)),
    }
}

/// A step without the method: `velocity(base, unit normal, Γ)` (the normal is 0 where ∇Γ is),
/// from the method's [`Avoidance::fallback_parts`].
fn fallback<const N: usize, M: Avoidance<N>>(
    method: &M,
    config: &ControllerConfig,
    q: &Vector<N>,
    flags: Flags,
    velocity: impl Fn(Vector<N>, Vector<N>, f64) -> Vector<N>,
) -> Result<Step<N>, FieldError> {
    Ok(fallback_from(
        config,
        q,
        flags,
        method.fallback_parts(q)?,
        velocity,
    ))
}

/// [`fallback`] from the skill's velocity, `Γ` and `∇Γ` at `q`, already known.
fn fallback_from<const N: usize>(
    config: &ControllerConfig,
    q: &Vector<N>,
    mut flags: Flags,
    (base, gamma, gradient): (Vector<N>, f64, Vector<N>),
    velocity: impl Fn(Vector<N>, Vector<N>, f64) -> Vector<N>,
) -> Step<N> {
    let gn = gradient.norm();
    let normal = if gn < 1e-12 {
        flags.insert(Flags::ZERO_GRADIENT);
        Vector::<N>::zeros()
    } else {
        gradient / gn
    };
    let v = velocity(base, normal, gamma);
    Step {
        next: q + config.dt * v,
        velocity: v,
        base_velocity: base,
        gamma,
        barrier: 0.0,
        flow_evaluations: 0,
        condition: f64::INFINITY,
        flags,
    }
}
