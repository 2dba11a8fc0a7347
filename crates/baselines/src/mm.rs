//! The modulation matrix (Huber et al.; docs/method.md (34)).

use fields::{ConfigDistanceField, FieldError, Modulation, Vector};

/// `q̇ = M(q) f_c(q)` with `M = E D E⁻¹`, `E = [n, e₁ … e_{d−1}]` the unit normal `n = ∇Γ/‖∇Γ‖`
/// (the reference direction taken as the normal, so `E` is orthonormal) and a tangent basis,
/// `D = diag(λ_n, λ_t, …)`, `λ_n = 1 − 1/Γ_M^{1/ρ}`, `λ_t = 1 + 1/Γ_M^{1/ρ}`,
/// `Γ_M = (Γ + 1)^{2p}` (so `Γ_M = 1`, `λ_n = 0` on the surface).
///
/// No tail effect: when the skill moves away from the obstacle (`f_c · n > 0`) the normal
/// component is kept (`λ_n = 1`). Where `∇Γ = 0` the normal is undefined and `M = I`. Inside
/// (`Γ ≤ 0`) the method is undefined: an `InsideObstacle` error.
///
/// A `fields::Modulation` of the skill's velocity: `fields::Modulated` makes it a vector
/// field, `diffeo_flow::ModulatedSkill` a method the execution step drives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModulationMatrix<G> {
    /// The distance.
    pub distance: G,
    /// Reactivity `ρ` (default 1).
    pub reactivity: f64,
    /// Power `p` (default 1).
    pub power: f64,
}

impl<G> ModulationMatrix<G> {
    /// With `ρ = p = 1`.
    pub fn new(distance: G) -> Self {
        Self {
            distance,
            reactivity: 1.0,
            power: 1.0,
        }
    }

    /// `(λ_n, λ_t)` at distance `gamma > 0`, before the tail rule.
    pub fn eigenvalues(&self, gamma: f64) -> (f64, f64) {
        let gm = power(gamma + 1.0, 2.0 * self.power);
        let s = 1.0 / power(gm, 1.0 / self.reactivity);
        (1.0 - s, 1.0 + s)
    }
}

impl<const N: usize, G: ConfigDistanceField<N>> Modulation<N> for ModulationMatrix<G> {
    fn modulate(&self, q: &Vector<N>, base_velocity: &Vector<N>) -> Result<Vector<N>, FieldError> {
        let f = *base_velocity;
        let (gamma, g) = self.distance.distance_and_grad_q(q);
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

/// The most obstacles a [`MultiModulation`] combines (their distances are kept on the stack).
pub const MAX_OBSTACLES: usize = 16;

/// The modulation of several obstacles by the distance-weighted product of the original
/// (Khansari-Zadeh and Billard): `M = Π_k M_k`, each `M_k` as in [`ModulationMatrix`] but with
/// `1/Γ_M,k^{1/ρ}` scaled by the weight
///
/// `ω_k = Π_{i≠k} (Γ_M,i − 1) / ((Γ_M,k − 1) + (Γ_M,i − 1))`,
///
/// which is 1 on obstacle `k`'s surface and 0 on every other's, so next to one obstacle its own
/// modulation acts alone (impenetrable as for one obstacle) and the others' are the identity.
/// With one obstacle it is [`ModulationMatrix`] exactly. The factors apply in the obstacles'
/// order, each with the no-tail rule on the velocity it receives; where a point touches two
/// surfaces at once both weights are 1. Inside any obstacle: `InsideObstacle`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MultiModulation<'o, G> {
    /// The obstacles' distances (at most [`MAX_OBSTACLES`]).
    pub obstacles: &'o [G],
    /// Reactivity `ρ` (default 1).
    pub reactivity: f64,
    /// Power `p` (default 1).
    pub power: f64,
}

impl<'o, G> MultiModulation<'o, G> {
    /// With `ρ = p = 1`.
    pub fn new(obstacles: &'o [G]) -> Self {
        Self {
            obstacles,
            reactivity: 1.0,
            power: 1.0,
        }
    }

    /// The weights `ω_k` for the values `Γ_M,k − 1` (all `≥ 0`), written into `out`.
    pub fn weights(excess: &[f64], out: &mut [f64]) {
        for (k, w) in out.iter_mut().enumerate().take(excess.len()) {
            *w = 1.0;
            for (i, &e) in excess.iter().enumerate() {
                if i == k {
                    continue;
                }
                let den = excess[k] + e;
                // Both on their surfaces: no preference (0/0 taken as 1).
                *w *= if den > 0.0 { e / den } else { 1.0 };
            }
        }
    }
}

impl<const N: usize, G: ConfigDistanceField<N>> Modulation<N> for MultiModulation<'_, G> {
    fn modulate(&self, q: &Vector<N>, base_velocity: &Vector<N>) -> Result<Vector<N>, FieldError> {
        let k = self.obstacles.len();
        if k > MAX_OBSTACLES {
            return Err(FieldError::TooMany {
                what: "obstacles of the modulation",
                found: k,
                max: MAX_OBSTACLES,
            });
        }
        let mut f = *base_velocity;
        let mut gm = [0.0; MAX_OBSTACLES];
        let mut normals = [Vector::<N>::zeros(); MAX_OBSTACLES];
        for (i, o) in self.obstacles.iter().enumerate() {
            let (gamma, g) = o.distance_and_grad_q(q);
            if !gamma.is_finite() || g.iter().any(|v| !v.is_finite()) {
                return Err(FieldError::NonFiniteOutput { what: "distance" });
            }
            if gamma <= 0.0 {
                return Err(FieldError::InsideObstacle { distance: gamma });
            }
            let gn = g.norm();
            normals[i] = if gn < 1e-12 { Vector::zeros() } else { g / gn };
            gm[i] = power(gamma + 1.0, 2.0 * self.power);
        }
        let mut excess = [0.0; MAX_OBSTACLES];
        for i in 0..k {
            excess[i] = gm[i] - 1.0;
        }
        let mut w = [0.0; MAX_OBSTACLES];
        Self::weights(&excess[..k], &mut w[..k]);
        for i in 0..k {
            let n = normals[i];
            if n == Vector::<N>::zeros() {
                continue;
            }
            let s = w[i] / power(gm[i], 1.0 / self.reactivity);
            let fn_ = f.dot(&n);
            let ln = if fn_ > 0.0 { 1.0 } else { 1.0 - s };
            f = ln * fn_ * n + (1.0 + s) * (f - fn_ * n);
        }
        Ok(f)
    }
}

/// `x^e`, with the defaults' exponents 1 and 2 written out. The compiler turns `powf` with a
/// constant exponent of 1 or 2 into `x` or `x·x` where it inlines the call and leaves the libm
/// call where it does not, and the two can differ in the last bit: how a build inlined would
/// move the benchmark's numbers. Written out, every build computes the same (and `x·x` is
/// correctly rounded).
fn power(x: f64, e: f64) -> f64 {
    if e == 1.0 {
        x
    } else if e == 2.0 {
        x * x
    } else {
        x.powf(e)
    }
}
