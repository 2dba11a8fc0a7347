//! The diffeomorphic transform with the natural-gradient pullback (Zhi et al., docs/method.md (36)).

use diffeo_flow::{
    Avoidance, Barrier, FlowSolver, Proposal, SdfFlow, skill_and_distance, solve_velocity,
};
use fields::{ConfigDistanceField, Diffeomorphism, FieldError, Vector, VectorField};
use nalgebra::{Const, DimMin};

/// `ẏ = G_ψ(y)⁻¹ f_c(ψ(y))`, `G_ψ = J_ψᵀ J_ψ`, as printed in docs/method.md (36), over any
/// diffeomorphism `ψ` (in the benchmarks the same flow as SDC, `diffeo_flow::SdfFlow`, with any
/// solver and barrier).
///
/// As printed this is not SDC's `J_ψ⁻¹ f_c(ψ(y))` even where `J_ψ` is orthogonal: there
/// `G = I` and DT returns `f_c(ψ(y)) = J_ψ · SDC` (tested with a reflection). The
/// natural-gradient pullback of a gradient field, `G⁻¹ J_ψᵀ f_c(ψ(y))`, would equal SDC for
/// every invertible `J_ψ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NaturalGradientDt<F, P> {
    /// The skill.
    pub base: F,
    /// The map ψ.
    pub map: P,
}

impl<const N: usize, F, P> VectorField<N> for NaturalGradientDt<F, P>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
    F: VectorField<N>,
    P: Diffeomorphism<N>,
{
    fn velocity(&self, y: &Vector<N>) -> Result<Vector<N>, FieldError> {
        let (x, j) = self.map.forward_with_jacobian(y)?;
        let f = self.base.velocity(&x)?;
        solve_velocity(
            &(j.transpose() * j),
            &f,
            "natural-gradient metric",
            "DT velocity",
        )
    }
}

/// DT over the SDF flow as a method of the execution step. Its velocity is a solve with
/// `J_ψᵀ J_ψ`, not with `J_ψ`, so it reports no Jacobian for the step's conditioning check (a
/// singular metric is still caught by the solve), and no flow evaluations: the benchmark's
/// records of DT have kept both at their empty values since they were first committed.
impl<const N: usize, F, G, B> Avoidance<N> for NaturalGradientDt<F, SdfFlow<N, G, B>>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
    F: VectorField<N>,
    G: ConfigDistanceField<N>,
    B: Barrier<N> + Copy,
{
    fn propose(
        &self,
        q: &Vector<N>,
        convex: bool,
        _base_at_state: bool,
    ) -> Result<Proposal<N>, FieldError> {
        let base_velocity = self.base.velocity(q)?;
        let velocity = if convex {
            let mut map = self.map.by_ref();
            map.solver = FlowSolver::Convex;
            NaturalGradientDt {
                base: &self.base,
                map,
            }
            .velocity(q)?
        } else {
            self.velocity(q)?
        };
        Ok(Proposal::without_flow(
            velocity,
            base_velocity,
            &self.map.distance,
            q,
        ))
    }

    fn fallback_parts(&self, q: &Vector<N>) -> Result<(Vector<N>, f64, Vector<N>), FieldError> {
        skill_and_distance(&self.base, &self.map.distance, q)
    }

    fn holds_at_goal(&self) -> bool {
        false
    }

    fn approach_share(&self, gamma: f64) -> f64 {
        self.map.barrier.active_share(gamma)
    }
}
