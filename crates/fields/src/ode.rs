//! Fixed-step explicit solvers (Euler, classic RK4, RK4 3/8 rule) for autonomous fields, kept
//! separate from the systems they integrate.

use crate::Vector;
use crate::error::{FieldError, IntegrationError};
use crate::field::VectorField;
use crate::trajectory::Trajectory;

/// Settings of a rollout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegrateConfig {
    /// Step size (seconds, or the field's time unit); positive and finite.
    pub dt: f64,
    /// Largest number of steps.
    pub max_steps: usize,
    /// Stop as soon as the speed `‖f(x)‖` at a state falls below this (convergence), if set.
    pub stop_speed: Option<f64>,
}

/// Counts of a rollout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RolloutStats {
    /// Steps taken.
    pub steps: usize,
    /// Field evaluations made.
    pub evaluations: usize,
    /// Whether the rollout stopped because the speed fell below `stop_speed`.
    pub converged: bool,
}

/// A finished rollout: every state with the field's velocity there, and its counts.
#[derive(Debug, Clone, PartialEq)]
pub struct Rollout {
    /// States and velocities, starting at the initial state.
    pub trajectory: Trajectory,
    /// Counts.
    pub stats: RolloutStats,
}

/// A fixed-step solver for `ẋ = f(x)`.
pub trait OdeSolver {
    /// A short name for tables.
    fn name(&self) -> &'static str;

    /// Field evaluations per step.
    fn stages(&self) -> usize;

    /// One step of size `dt` from `x`, given the slope `k1 = f(x)` already evaluated there.
    fn step_from_slope<const D: usize, F: VectorField<D> + ?Sized>(
        &self,
        field: &F,
        x: &Vector<D>,
        k1: &Vector<D>,
        dt: f64,
    ) -> Result<Vector<D>, FieldError>;

    /// One step of size `dt` from `x`.
    fn step<const D: usize, F: VectorField<D> + ?Sized>(
        &self,
        field: &F,
        x: &Vector<D>,
        dt: f64,
    ) -> Result<Vector<D>, FieldError> {
        let k1 = field.velocity(x)?;
        self.step_from_slope(field, x, &k1, dt)
    }

    /// Integrates from `x0` with `config`, recording every state and the velocity there.
    ///
    /// The rollout ends after `max_steps` steps or, with `stop_speed`, at the first state whose
    /// speed is below it (that state is included). A field failure or a non-finite state ends it
    /// with [`IntegrationError::Field`], which keeps the trajectory up to the last good state.
    fn integrate<const D: usize, F: VectorField<D> + ?Sized>(
        &self,
        field: &F,
        x0: &Vector<D>,
        config: &IntegrateConfig,
    ) -> Result<Rollout, IntegrationError> {
        if !(config.dt.is_finite() && config.dt > 0.0) {
            return Err(IntegrationError::InvalidConfig(
                "dt must be positive and finite",
            ));
        }
        if config.max_steps == 0 {
            return Err(IntegrationError::InvalidConfig(
                "max_steps must be at least 1",
            ));
        }
        if config
            .stop_speed
            .is_some_and(|s| !(s.is_finite() && s >= 0.0))
        {
            return Err(IntegrationError::InvalidConfig(
                "stop_speed must be finite and non-negative",
            ));
        }
        if !x0.iter().all(|v| v.is_finite()) {
            return Err(IntegrationError::NonFiniteStart);
        }
        let mut trajectory = Trajectory::empty(D, true).map_err(|_| {
            IntegrationError::InvalidConfig("the state dimension must be at least 1")
        })?;
        let mut x = *x0;
        let mut stats = RolloutStats {
            steps: 0,
            evaluations: 0,
            converged: false,
        };
        let fail =
            |step: usize, source: FieldError, partial: &Trajectory| IntegrationError::Field {
                step,
                time: step as f64 * config.dt,
                source,
                partial: Box::new(partial.clone()),
            };
        loop {
            let t = stats.steps as f64 * config.dt;
            let k1 = field
                .velocity(&x)
                .and_then(|k| finite(k, "the velocity"))
                .map_err(|e| fail(stats.steps, e, &trajectory))?;
            stats.evaluations += 1;
            trajectory
                .push(t, x.as_slice(), Some(k1.as_slice()))
                .map_err(|_| {
                    fail(
                        stats.steps,
                        FieldError::NonFiniteOutput { what: "the state" },
                        &trajectory,
                    )
                })?;
            if config.stop_speed.is_some_and(|s| k1.norm() < s) {
                stats.converged = true;
                break;
            }
            if stats.steps == config.max_steps {
                break;
            }
            x = self
                .step_from_slope(field, &x, &k1, config.dt)
                .and_then(|x| finite(x, "the state"))
                .map_err(|e| fail(stats.steps, e, &trajectory))?;
            stats.evaluations += self.stages() - 1;
            stats.steps += 1;
        }
        Ok(Rollout { trajectory, stats })
    }
}

fn finite<const D: usize>(v: Vector<D>, what: &'static str) -> Result<Vector<D>, FieldError> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(v)
    } else {
        Err(FieldError::NonFiniteOutput { what })
    }
}

/// Explicit Euler: `x + dt·f(x)` (first order).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Euler;

/// The classic fourth-order Runge–Kutta method.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rk4;

/// Kutta's fourth-order 3/8 rule (the solver the paper rolls out with).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rk4ThreeEighths;

impl OdeSolver for Euler {
    fn name(&self) -> &'static str {
        "euler"
    }
    fn stages(&self) -> usize {
        1
    }
    fn step_from_slope<const D: usize, F: VectorField<D> + ?Sized>(
        &self,
        _field: &F,
        x: &Vector<D>,
        k1: &Vector<D>,
        dt: f64,
    ) -> Result<Vector<D>, FieldError> {
        Ok(x + k1 * dt)
    }
}

impl OdeSolver for Rk4 {
    fn name(&self) -> &'static str {
        "rk4"
    }
    fn stages(&self) -> usize {
        4
    }
    fn step_from_slope<const D: usize, F: VectorField<D> + ?Sized>(
        &self,
        field: &F,
        x: &Vector<D>,
        k1: &Vector<D>,
        dt: f64,
    ) -> Result<Vector<D>, FieldError> {
        let k2 = field.velocity(&(x + k1 * (0.5 * dt)))?;
        let k3 = field.velocity(&(x + k2 * (0.5 * dt)))?;
        let k4 = field.velocity(&(x + k3 * dt))?;
        Ok(x + (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0))
    }
}

impl OdeSolver for Rk4ThreeEighths {
    fn name(&self) -> &'static str {
        "rk4-3/8"
    }
    fn stages(&self) -> usize {
        4
    }
    fn step_from_slope<const D: usize, F: VectorField<D> + ?Sized>(
        &self,
        field: &F,
        x: &Vector<D>,
        k1: &Vector<D>,
        dt: f64,
    ) -> Result<Vector<D>, FieldError> {
        let k2 = field.velocity(&(x + k1 * (dt / 3.0)))?;
        let k3 = field.velocity(&(x + (k2 - k1 / 3.0) * dt))?;
        let k4 = field.velocity(&(x + (k1 - k2 + k3) * dt))?;
        Ok(x + (k1 + (k2 + k3) * 3.0 + k4) * (dt / 8.0))
    }
}

/// One of the fixed-step solvers, chosen at run time (for configs and command lines).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum FixedStep {
    /// [`Euler`].
    Euler,
    /// [`Rk4`].
    Rk4,
    /// [`Rk4ThreeEighths`].
    #[default]
    Rk4ThreeEighths,
}

impl OdeSolver for FixedStep {
    fn name(&self) -> &'static str {
        match self {
            Self::Euler => Euler.name(),
            Self::Rk4 => Rk4.name(),
            Self::Rk4ThreeEighths => Rk4ThreeEighths.name(),
        }
    }
    fn stages(&self) -> usize {
        match self {
            Self::Euler => Euler.stages(),
            Self::Rk4 => Rk4.stages(),
            Self::Rk4ThreeEighths => Rk4ThreeEighths.stages(),
        }
    }
    fn step_from_slope<const D: usize, F: VectorField<D> + ?Sized>(
        &self,
        field: &F,
        x: &Vector<D>,
        k1: &Vector<D>,
        dt: f64,
    ) -> Result<Vector<D>, FieldError> {
        match self {
            Self::Euler => Euler.step_from_slope(field, x, k1, dt),
            Self::Rk4 => Rk4.step_from_slope(field, x, k1, dt),
            Self::Rk4ThreeEighths => Rk4ThreeEighths.step_from_slope(field, x, k1, dt),
        }
    }
}
