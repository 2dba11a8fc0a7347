//! The diffeomorphic transform with the natural-gradient pullback (Zhi et al., docs/method.md (36)).

use diffeo_flow::{Barrier, SdfFlow, solve_velocity};
use fields::{ConfigDistanceField, FieldError, Vector, VectorField};
use nalgebra::{Const, DimMin};

/// `ẏ = G_ψ(y)⁻¹ f_c(ψ(y))`, `G_ψ = J_ψᵀ J_ψ`, as printed in docs/method.md (36), over the same
/// flow ψ as SDC (any solver and barrier of `diffeo-flow`).
///
/// As printed this is not SDC's `J_ψ⁻¹ f_c(ψ(y))` even where `J_ψ` is orthogonal: there
/// `G = I` and DT returns `f_c(ψ(y)) = J_ψ · SDC` (tested with a reflection). The
/// natural-gradient pullback of a gradient field, `G⁻¹ J_ψᵀ f_c(ψ(y))`, would equal SDC for
/// every invertible `J_ψ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NaturalGradientDt<const N: usize, F, G, B> {
    /// The skill.
    pub base: F,
    /// The flow ψ.
    pub flow: SdfFlow<N, G, B>,
}

impl<const N: usize, F, G, B> VectorField<N> for NaturalGradientDt<N, F, G, B>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
    F: VectorField<N>,
    G: ConfigDistanceField<N>,
    B: Barrier<N>,
{
    fn velocity(&self, y: &Vector<N>) -> Result<Vector<N>, FieldError> {
        let r = self.flow.flow(y)?;
        let f = self.base.velocity(&r.point)?;
        let g = r.jacobian.transpose() * r.jacobian;
        solve_velocity(&g, &f, "natural-gradient metric", "DT velocity")
    }
}
