//! The repulsive potential field (docs/method.md (37)-(38)).

use fields::{ConfigDistanceField, FieldError, Modulation, Vector};

/// `q̇ = f_c − ∇V` with `V = ½ η (1/(Γ − t_safe) − 1)²` as printed (37)-(38): the repulsion
/// grows without bound at `Γ = t_safe`, vanishes at `Γ − t_safe = 1`, and beyond that the
/// printed potential pulls weakly back toward that distance (bounded by `η`; with the paper's
/// `η = 1e-4` negligible). Inside `Γ ≤ t_safe`: an `InsideObstacle` error. A
/// `fields::Modulation` of the skill's velocity, like [`crate::ModulationMatrix`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arpf<G> {
    /// The distance.
    pub distance: G,
    /// Gain `η` (paper: 1e-4).
    pub eta: f64,
    /// Safety distance `t_safe` (paper: 0.1).
    pub t_safe: f64,
}

impl<G> Arpf<G> {
    /// With the paper's `η = 1e-4`, `t_safe = 0.1`.
    pub fn new(distance: G) -> Self {
        Self {
            distance,
            eta: 1e-4,
            t_safe: 0.1,
        }
    }

    /// `V(Γ)` and `dV/dΓ`.
    pub fn potential(&self, gamma: f64) -> (f64, f64) {
        let u = gamma - self.t_safe;
        let a = 1.0 / u - 1.0;
        (0.5 * self.eta * a * a, -self.eta * a / (u * u))
    }
}

impl<const N: usize, G: ConfigDistanceField<N>> Modulation<N> for Arpf<G> {
    fn modulate(&self, q: &Vector<N>, base_velocity: &Vector<N>) -> Result<Vector<N>, FieldError> {
        let f = *base_velocity;
        let (gamma, g) = self.distance.distance_and_grad_q(q);
        if !gamma.is_finite() || g.iter().any(|v| !v.is_finite()) {
            return Err(FieldError::NonFiniteOutput { what: "distance" });
        }
        if gamma <= self.t_safe {
            return Err(FieldError::InsideObstacle { distance: gamma });
        }
        let (_, dv) = self.potential(gamma);
        Ok(f - dv * g)
    }
}
