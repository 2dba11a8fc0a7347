//! The modulation matrix (Huber et al.; method.md (34)).

use fields::{ConfigDistanceField, FieldError, Vector, VectorField};

/// `q̇ = M(q) f_c(q)` with `M = E D E⁻¹`, `E = [n, e₁ … e_{d−1}]` the unit normal `n = ∇Γ/‖∇Γ‖`
/// (the reference direction taken as the normal, so `E` is orthonormal) and a tangent basis,
/// `D = diag(λ_n, λ_t, …)`, `λ_n = 1 − 1/Γ_M^{1/ρ}`, `λ_t = 1 + 1/Γ_M^{1/ρ}`,
/// `Γ_M = (Γ + 1)^{2p}` (so `Γ_M = 1`, `λ_n = 0` on the surface).
///
/// No tail effect: when the skill moves away from the obstacle (`f_c · n > 0`) the normal
/// component is kept (`λ_n = 1`). Where `∇Γ = 0` the normal is undefined and `M = I`. Inside
/// (`Γ ≤ 0`) the method is undefined: an `InsideObstacle` error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModulationMatrix<F, G> {
    /// The skill.
    pub base: F,
    /// The distance.
    pub distance: G,
    /// Reactivity `ρ` (default 1).
    pub reactivity: f64,
    /// Power `p` (default 1).
    pub power: f64,
}

impl<F, G> ModulationMatrix<F, G> {
    /// With `ρ = p = 1`.
    pub fn new(base: F, distance: G) -> Self {
        Self {
            base,
            distance,
            reactivity: 1.0,
            power: 1.0,
        }
    }

    /// `(λ_n, λ_t)` at distance `gamma > 0`, before the tail rule.
    pub fn eigenvalues(&self, gamma: f64) -> (f64, f64) {
        let gm = (gamma + 1.0).powf(2.0 * self.power);
        let s = 1.0 / gm.powf(1.0 / self.reactivity);
        (1.0 - s, 1.0 + s)
    }
}

impl<const N: usize, F: VectorField<N>, G: ConfigDistanceField<N>> VectorField<N>
    for ModulationMatrix<F, G>
{
    fn velocity(&self, q: &Vector<N>) -> Result<Vector<N>, FieldError> {
        let f = self.base.velocity(q)?;
        let (gamma, g) = self.distance.distance_and_gradient(q);
        if !gamma.is_finite() || g.iter().any(|v| !v.is_finite()) {
            return Err(FieldError::NonFiniteOutput { what: "distance" });
        }
        if gamma <= 0.0 {
            return Err(FieldError::InsideObstacle { distance: gamma });
        }
        let gn = g.norm();
        if gn < 1e-12 {
            return Ok(f);
        }
        let n = g / gn;
        let (mut ln, lt) = self.eigenvalues(gamma);
        let fn_ = f.dot(&n);
        if fn_ > 0.0 {
            ln = 1.0;
        }
        // E D Eᵀ f with E orthonormal: λ_n (f·n) n + λ_t (f − (f·n) n).
        Ok(ln * fn_ * n + lt * (f - fn_ * n))
    }
}
