//! Barrier functions `b(q) > 0` that scale the generator `V = −b ∇Γ` (method.md §3, (19)).

use fields::{Matrix, Vector};

/// The distance at a configuration with its first two derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DistanceJet<const N: usize> {
    /// `Γ(q)`.
    pub value: f64,
    /// `∇Γ(q)`.
    pub gradient: Vector<N>,
    /// `∇²Γ(q)`.
    pub hessian: Matrix<N>,
}

/// A barrier: a positive weight of the generator that depends on the state through the distance.
pub trait Barrier<const N: usize> {
    /// `b(q)` and `∇_q b(q)`, or `None` where the barrier is not defined (at or inside its
    /// safety distance).
    fn eval(&self, q: &Vector<N>, distance: &DistanceJet<N>) -> Option<(f64, Vector<N>)>;

    /// The distance at or below which the barrier is not defined.
    fn safety_distance(&self) -> f64;
}

/// The inverse barrier (19): `b = s_grad / (Γ − t_save)` for `Γ > t_save`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InverseBarrier {
    /// Gain `s_grad` (paper: 0.1 for SDC and DT, 0.05 for SDDC).
    pub s_grad: f64,
    /// Safety distance `t_save` (paper: 0.1).
    pub t_save: f64,
}

impl Default for InverseBarrier {
    /// `s_grad = 0.1`, `t_save = 0.1`.
    fn default() -> Self {
        Self {
            s_grad: 0.1,
            t_save: 0.1,
        }
    }
}

impl<const N: usize> Barrier<N> for InverseBarrier {
    fn eval(&self, _q: &Vector<N>, d: &DistanceJet<N>) -> Option<(f64, Vector<N>)> {
        let u = d.value - self.t_save;
        if u <= 0.0 || !u.is_finite() {
            return None;
        }
        let b = self.s_grad / u;
        Some((b, -(b / u) * d.gradient))
    }

    fn safety_distance(&self) -> f64 {
        self.t_save
    }
}

/// A barrier multiplied by a smooth cutoff `χ(Γ)`: 1 up to `start`, 0 from `end` on, with the
/// quintic smoothstep between (C², decreasing), so the flow leaves the field untouched beyond
/// `end` and SDC keeps the skill's goal there (method.md §3, fact 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompactSupport<B> {
    /// The barrier being cut off.
    pub inner: B,
    /// Distance where the cutoff begins.
    pub start: f64,
    /// Distance beyond which the barrier is zero (`end > start`).
    pub end: f64,
}

impl<B> CompactSupport<B> {
    /// `χ(Γ)` and `χ'(Γ)`.
    pub fn cutoff(&self, gamma: f64) -> (f64, f64) {
        if gamma <= self.start {
            return (1.0, 0.0);
        }
        if gamma >= self.end {
            return (0.0, 0.0);
        }
        let w = self.end - self.start;
        let x = (gamma - self.start) / w;
        let s = x * x * x * (10.0 + x * (-15.0 + 6.0 * x));
        let ds = 30.0 * x * x * (1.0 - x) * (1.0 - x) / w;
        (1.0 - s, -ds)
    }
}

impl<const N: usize, B: Barrier<N>> Barrier<N> for CompactSupport<B> {
    fn eval(&self, q: &Vector<N>, d: &DistanceJet<N>) -> Option<(f64, Vector<N>)> {
        let (chi, dchi) = self.cutoff(d.value);
        if chi == 0.0 {
            return Some((0.0, Vector::<N>::zeros()));
        }
        let (b, db) = self.inner.eval(q, d)?;
        Some((b * chi, db * chi + (b * dchi) * d.gradient))
    }

    fn safety_distance(&self) -> f64 {
        self.inner.safety_distance()
    }
}
