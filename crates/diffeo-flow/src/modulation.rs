//! SDDC (26) and SDC (27) as vector fields over any base system, with optional friction
//! (28)-(29).

use fields::{ConfigDistanceField, FieldError, Matrix, Vector, VectorField};
use nalgebra::{Const, DimMin};

use crate::barrier::Barrier;
use crate::flow::{FlowSolver, SdfFlow};

/// The friction of (28)-(29): `ẏ_f = η_f ‖f_c(y)‖ / ‖f_m(y)‖ · f_m(y)`,
/// `η_f = 1 − 1/(1 + β_f Γ)²`, so speed is kept at the base system's far from obstacles and
/// falls to zero at the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction {
    /// `β_f > 0`.
    pub beta: f64,
}

impl Friction {
    /// `η_f(Γ)` (0 for `Γ ≤ 0`).
    pub fn factor(&self, gamma: f64) -> f64 {
        if gamma <= 0.0 {
            return 0.0;
        }
        1.0 - 1.0 / (1.0 + self.beta * gamma).powi(2)
    }

    /// The friction-scaled velocity; a zero modulated velocity stays zero.
    pub fn apply<const N: usize>(
        &self,
        gamma: f64,
        base: &Vector<N>,
        modulated: &Vector<N>,
    ) -> Vector<N> {
        let m = modulated.norm();
        if m == 0.0 {
            return *modulated;
        }
        (self.factor(gamma) * base.norm() / m) * modulated
    }
}

/// `A v = f` by LU: `fields::solve`, the solve `fields::Pullback` uses too (SDC is the
/// pullback of its base through the flow; SDDC solves the same system at `f_c(y)`).
pub use fields::solve as solve_velocity;

/// Which coordinate change: the differential one (26), SDDC, or the coordinate change (27),
/// SDC.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Change {
    /// SDDC: `ẏ = J_ψ(y)⁻¹ f_c(y)` (keeps the goal).
    Sddc,
    /// SDC: `ẏ = J_ψ(y)⁻¹ f_c(ψ(y))` (a pullback: contracting in the metric `J_ψᵀ J_ψ`).
    Sdc,
}

/// The SDF diffeomorphic transform of a base field: SDDC or SDC, optionally with friction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transformed<const N: usize, F, G, B> {
    /// The base system `f_c`.
    pub base: F,
    /// The flow `ψ`.
    pub flow: SdfFlow<N, G, B>,
    /// SDDC or SDC.
    pub variant: Change,
    /// Friction, if any.
    pub friction: Option<Friction>,
}

/// One evaluation with its intermediate values (for diagnostics and logs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation<const N: usize> {
    /// `f_c` at the point it is evaluated (`y` for SDDC, `ψ(y)` for SDC).
    pub base_velocity: Vector<N>,
    /// `f_c(y)`: always for SDDC (it is `base_velocity`) and with friction (its speed needs
    /// it); for SDC without friction only when asked ([`Transformed::evaluate_parts`]), since
    /// its velocity needs `f_c` at `ψ(y)` alone.
    pub base_at_state: Option<Vector<N>>,
    /// The executed velocity.
    pub velocity: Vector<N>,
    /// `ψ(y)`.
    pub image: Vector<N>,
    /// `J_ψ(y)`.
    pub jacobian: Matrix<N>,
    /// `Γ`, `∇Γ`, `∇²Γ` at `y`.
    pub distance: crate::barrier::DistanceJet<N>,
    /// `b(y)`.
    pub barrier: f64,
    /// Generator evaluations of the flow.
    pub flow_evaluations: usize,
}

impl<const N: usize, F, G, B> Transformed<N, F, G, B>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
    F: VectorField<N>,
    G: ConfigDistanceField<N>,
    B: Barrier<N>,
{
    /// Evaluates the modulated field at `y` with its intermediates.
    pub fn evaluate(&self, y: &Vector<N>) -> Result<Evaluation<N>, FieldError> {
        self.evaluate_with(y, self.flow.solver)
    }

    /// [`Self::evaluate`] with another flow solver.
    pub fn evaluate_with(
        &self,
        y: &Vector<N>,
        solver: FlowSolver,
    ) -> Result<Evaluation<N>, FieldError> {
        self.evaluate_parts(y, solver, true)
    }

    /// [`Self::evaluate_with`], evaluating `f_c(y)` for SDC without friction only if
    /// `base_at_state` (SDC's velocity needs the base at `ψ(y)` alone: one base evaluation per
    /// call instead of two).
    pub fn evaluate_parts(
        &self,
        y: &Vector<N>,
        solver: FlowSolver,
        base_at_state: bool,
    ) -> Result<Evaluation<N>, FieldError> {
        let r = self.flow.flow_with(y, solver)?;
        let (base_velocity, base_at_state) = match self.variant {
            Change::Sddc => {
                let f = self.base.velocity(y)?;
                (f, Some(f))
            }
            Change::Sdc => {
                let at_state = if base_at_state || self.friction.is_some() {
                    Some(self.base.velocity(y)?)
                } else {
                    None
                };
                (self.base.velocity(&r.point)?, at_state)
            }
        };
        let mut velocity = solve_velocity(
            &r.jacobian,
            &base_velocity,
            "flow Jacobian",
            "modulated velocity",
        )?;
        let gamma = r.start.value;
        if let Some(friction) = &self.friction {
            let speed_from = base_at_state.unwrap_or(base_velocity);
            velocity = friction.apply(gamma, &speed_from, &velocity);
        }
        Ok(Evaluation {
            base_velocity,
            base_at_state,
            velocity,
            image: r.point,
            jacobian: r.jacobian,
            distance: r.start,
            barrier: r.start_barrier,
            flow_evaluations: r.evaluations,
        })
    }
}

impl<const N: usize, F, G, B> VectorField<N> for Transformed<N, F, G, B>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
    F: VectorField<N>,
    G: ConfigDistanceField<N>,
    B: Barrier<N>,
{
    fn velocity(&self, y: &Vector<N>) -> Result<Vector<N>, FieldError> {
        Ok(self.evaluate(y)?.velocity)
    }
}
