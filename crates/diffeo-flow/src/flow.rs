//! The flow `ψ` of the generator `V = −b ∇Γ` (22)-(25), its Jacobian and its inverse.

use std::marker::PhantomData;

use fields::{ConfigDistanceField, Diffeomorphism, FieldError, Matrix, Vector};
use nalgebra::{Const, DimMin};

use crate::barrier::{Barrier, DistanceJet};

/// How the flow is integrated over its horizon (Table V).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlowSolver {
    /// One explicit step over the whole horizon: `ψ(y) = y + t V(y)`, `J = I + t DV(y)`.
    Convex,
    /// `steps` explicit Euler steps.
    Euler {
        /// Number of steps (≥ 1).
        steps: usize,
    },
    /// `steps` classical Runge–Kutta steps.
    Rk4 {
        /// Number of steps (≥ 1).
        steps: usize,
    },
}

impl FlowSolver {
    /// Number of steps of the map.
    pub fn steps(self) -> usize {
        match self {
            Self::Convex => 1,
            Self::Euler { steps } | Self::Rk4 { steps } => steps.max(1),
        }
    }
}

/// The generator at a state: `V`, `DV`, the distance jet and the barrier value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Generator<const N: usize> {
    /// `V(q) = −b ∇Γ`.
    pub velocity: Vector<N>,
    /// `DV(q) = −∇Γ ∇bᵀ − b ∇²Γ`.
    pub jacobian: Matrix<N>,
    /// `Γ`, `∇Γ`, `∇²Γ` at `q`.
    pub distance: DistanceJet<N>,
    /// `b(q)`.
    pub barrier: f64,
}

/// The image of a point with the map's Jacobian.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowResult<const N: usize> {
    /// `ψ(y)`.
    pub point: Vector<N>,
    /// `J_ψ(y)`, the Jacobian of the numerical map (exact for that map, not an approximation
    /// of the exact flow's).
    pub jacobian: Matrix<N>,
    /// Generator evaluations used.
    pub evaluations: usize,
    /// `Γ`, `∇Γ`, `∇²Γ` at the start point `y`.
    pub start: DistanceJet<N>,
    /// `b(y)`.
    pub start_barrier: f64,
}

/// The SDF diffeomorphic transform `ψ`: the time-`horizon` map of `V = −b ∇Γ`, integrated by
/// `solver`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SdfFlow<const N: usize, G, B> {
    /// The distance (`Γ`, `∇Γ`, `∇²Γ` in configuration space).
    pub distance: G,
    /// The barrier `b`.
    pub barrier: B,
    /// Flow time `t` (default 1).
    pub horizon: f64,
    /// The integrator.
    pub solver: FlowSolver,
    dim: PhantomData<[(); N]>,
}

/// Newton iterations allowed for the inverse.
const NEWTON_ITERATIONS: usize = 60;

impl<const N: usize, G, B: Copy> SdfFlow<N, G, B> {
    /// The same flow borrowing its distance and copying its barrier, so that a baseline or
    /// another solver can run on it without cloning a distance that owns data.
    pub fn by_ref(&self) -> SdfFlow<N, &G, B> {
        SdfFlow {
            distance: &self.distance,
            barrier: self.barrier,
            horizon: self.horizon,
            solver: self.solver,
            dim: PhantomData,
        }
    }
}

impl<const N: usize, G: ConfigDistanceField<N>, B: Barrier<N>> SdfFlow<N, G, B>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    /// A flow with horizon 1.
    pub fn new(distance: G, barrier: B, solver: FlowSolver) -> Self {
        Self {
            distance,
            barrier,
            horizon: 1.0,
            solver,
            dim: PhantomData,
        }
    }

    /// The distance jet at `q`, checked for finiteness.
    #[inline]
    pub fn distance_jet(&self, q: &Vector<N>) -> Result<DistanceJet<N>, FieldError> {
        let (value, gradient, hessian) = self.distance.distance_grad_hess_q(q);
        let finite = value.is_finite()
            && gradient.iter().all(|v| v.is_finite())
            && hessian.iter().all(|v| v.is_finite());
        if !finite {
            return Err(FieldError::NonFiniteOutput { what: "distance" });
        }
        Ok(DistanceJet {
            value,
            gradient,
            hessian,
        })
    }

    /// `V`, `DV` at `q`; fails where the barrier is undefined (reporting flow time `time`).
    #[inline]
    pub fn generator(&self, q: &Vector<N>, time: f64) -> Result<Generator<N>, FieldError> {
        self.generator_at(q, self.distance_jet(q)?, time)
    }

    /// `V`, `DV` at `q` from an already evaluated distance jet.
    #[inline]
    fn generator_at(
        &self,
        q: &Vector<N>,
        distance: DistanceJet<N>,
        time: f64,
    ) -> Result<Generator<N>, FieldError> {
        let (b, db) = self
            .barrier
            .eval(q, &distance)?
            .ok_or(FieldError::BarrierReached {
                distance: distance.value,
                time,
            })?;
        let g = distance.gradient;
        Ok(Generator {
            velocity: -b * g,
            jacobian: -(g * db.transpose()) - b * distance.hessian,
            distance,
            barrier: b,
        })
    }

    /// `ψ(y)` and `J_ψ(y)`.
    ///
    /// Fails with `NonFiniteInput` for a non-finite `y`, `InsideObstacle` if `y` is at or inside
    /// the barrier, and `BarrierReached` if a solver stage lands there (docs/method.md §3, fact 1).
    pub fn flow(&self, y: &Vector<N>) -> Result<FlowResult<N>, FieldError> {
        self.flow_with(y, self.solver)
    }

    /// [`Self::flow`] with another solver (the controller's fallback to Convex).
    pub fn flow_with(
        &self,
        y: &Vector<N>,
        solver: FlowSolver,
    ) -> Result<FlowResult<N>, FieldError> {
        if y.iter().any(|v| !v.is_finite()) {
            return Err(FieldError::NonFiniteInput);
        }
        let start = self.distance_jet(y)?;
        if start.value <= self.barrier.safety_distance() {
            return Err(FieldError::InsideObstacle {
                distance: start.value,
            });
        }
        let t = self.horizon;
        let eye = Matrix::<N>::identity();
        // The first generator evaluation reuses the start point's distance jet.
        let first = self.generator_at(y, start, 0.0)?;
        let (point, jacobian, evaluations) = match solver {
            FlowSolver::Convex => (y + t * first.velocity, eye + t * first.jacobian, 1),
            FlowSolver::Euler { steps } => {
                let n = steps.max(1);
                let h = t / n as f64;
                let (mut q, mut j, mut g) = (*y, eye, first);
                for k in 0..n {
                    j = (eye + h * g.jacobian) * j;
                    q += h * g.velocity;
                    if k + 1 < n {
                        g = self.generator(&q, (k + 1) as f64 * h)?;
                    }
                }
                (q, j, n)
            }
            FlowSolver::Rk4 { steps } => {
                let n = steps.max(1);
                let h = t / n as f64;
                let (mut q, mut j, mut g1) = (*y, eye, first);
                for k in 0..n {
                    let t0 = k as f64 * h;
                    // RK4 on the pair (q, J) with J̇ = DV(q) J: the exact Jacobian of the step.
                    let (k1, m1) = (g1.velocity, g1.jacobian * j);
                    let g2 = self.generator(&(q + 0.5 * h * k1), t0 + 0.5 * h)?;
                    let (k2, m2) = (g2.velocity, g2.jacobian * (j + 0.5 * h * m1));
                    let g3 = self.generator(&(q + 0.5 * h * k2), t0 + 0.5 * h)?;
                    let (k3, m3) = (g3.velocity, g3.jacobian * (j + 0.5 * h * m2));
                    let g4 = self.generator(&(q + h * k3), t0 + h)?;
                    let (k4, m4) = (g4.velocity, g4.jacobian * (j + h * m3));
                    q += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
                    j += (h / 6.0) * (m1 + 2.0 * m2 + 2.0 * m3 + m4);
                    if k + 1 < n {
                        g1 = self.generator(&q, t0 + h)?;
                    }
                }
                (q, j, 4 * n)
            }
        };
        Ok(FlowResult {
            point,
            jacobian,
            evaluations,
            start,
            start_barrier: first.barrier,
        })
    }

    /// `ψ⁻¹(x)`: Newton's method on the numerical map `ψ(y) = x` (so `ψ(ψ⁻¹(x)) = x` to
    /// 1e-12 whatever the solver), started from the backward flow of `x` where that is
    /// defined, with step halving whenever a trial point leaves the map's domain.
    pub fn invert(&self, x: &Vector<N>) -> Result<Vector<N>, FieldError> {
        if x.iter().any(|v| !v.is_finite()) {
            return Err(FieldError::NonFiniteInput);
        }
        let mut y = self.backward_guess(x).unwrap_or(*x);
        let tol = 1e-12 * (1.0 + x.norm());
        let mut current = self.flow(&y);
        // A guess outside the domain: walk up the gradient until the map is defined.
        let mut tries = 0;
        while current.is_err() && tries < 60 {
            let jet = self.distance_jet(&y)?;
            let gn = jet.gradient.norm();
            if gn == 0.0 {
                break;
            }
            let deficit = self.barrier.safety_distance() - jet.value;
            y += (deficit.max(0.0) + 1e-3 * (1 + tries) as f64) / gn * jet.gradient / gn;
            current = self.flow(&y);
            tries += 1;
        }
        let mut result = current?;
        let mut residual = (result.point - x).norm();
        for _ in 0..NEWTON_ITERATIONS {
            if residual <= tol {
                return Ok(y);
            }
            let step =
                result
                    .jacobian
                    .lu()
                    .solve(&(result.point - x))
                    .ok_or(FieldError::Singular {
                        what: "flow Jacobian",
                    })?;
            let mut alpha = 1.0;
            loop {
                let trial = y - alpha * step;
                if let Ok(r) = self.flow(&trial) {
                    let res = (r.point - x).norm();
                    if res < residual || alpha < 1e-6 {
                        y = trial;
                        result = r;
                        residual = res;
                        break;
                    }
                }
                alpha *= 0.5;
                if alpha < 1e-9 {
                    return Err(FieldError::NotConverged {
                        what: "flow inverse (line search)",
                        residual,
                    });
                }
            }
        }
        if residual <= tol {
            Ok(y)
        } else {
            Err(FieldError::NotConverged {
                what: "flow inverse",
                residual,
            })
        }
    }

    /// The backward flow (integrating `−V` with the same solver), used as Newton's start.
    fn backward_guess(&self, x: &Vector<N>) -> Option<Vector<N>> {
        let n = self.solver.steps();
        let h = self.horizon / n as f64;
        let mut q = *x;
        for _ in 0..n {
            let v = self.generator(&q, 0.0).ok()?.velocity;
            q -= h * v;
        }
        q.iter().all(|v| v.is_finite()).then_some(q)
    }
}

impl<const N: usize, G: ConfigDistanceField<N>, B: Barrier<N>> Diffeomorphism<N>
    for SdfFlow<N, G, B>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    fn forward(&self, y: &Vector<N>) -> Result<Vector<N>, FieldError> {
        Ok(self.flow(y)?.point)
    }

    fn inverse(&self, x: &Vector<N>) -> Result<Vector<N>, FieldError> {
        self.invert(x)
    }

    fn jacobian(&self, y: &Vector<N>) -> Result<Matrix<N>, FieldError> {
        Ok(self.flow(y)?.jacobian)
    }

    fn forward_with_jacobian(&self, y: &Vector<N>) -> Result<(Vector<N>, Matrix<N>), FieldError> {
        let r = self.flow(y)?;
        Ok((r.point, r.jacobian))
    }
}
