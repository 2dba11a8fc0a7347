//! Barrier functions `b(q) > 0` that scale the generator `V = −b ∇Γ` (docs/method.md §3, (19)).

use fields::{FieldError, Matrix, Vector, VectorField};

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

/// A barrier: a non-negative weight of the generator that depends on the state (through the
/// distance, and for the swept factor through the skill's velocity).
pub trait Barrier<const N: usize> {
    /// `b(q)` and `∇_q b(q)`; `Ok(None)` where the barrier is not defined (at or inside its
    /// safety distance); `Err` when something it depends on cannot be evaluated.
    fn eval(
        &self,
        q: &Vector<N>,
        distance: &DistanceJet<N>,
    ) -> Result<Option<(f64, Vector<N>)>, FieldError>;

    /// The distance at or below which the barrier is not defined.
    fn safety_distance(&self) -> f64;

    /// The share of the barrier still acting at distance `gamma`, in `[0, 1]`: 1 for a
    /// barrier without a compact support, `χ(Γ)` for one cut off by [`CompactSupport`]. The
    /// execution step's tapered fallback ([`crate::ApproachFallback::Tapered`]) removes this
    /// share of the skill's approach to the obstacle.
    fn active_share(&self, _gamma: f64) -> f64 {
        1.0
    }
}

impl<const N: usize, T: Barrier<N> + ?Sized> Barrier<N> for &T {
    fn eval(
        &self,
        q: &Vector<N>,
        d: &DistanceJet<N>,
    ) -> Result<Option<(f64, Vector<N>)>, FieldError> {
        (**self).eval(q, d)
    }

    fn safety_distance(&self) -> f64 {
        (**self).safety_distance()
    }

    fn active_share(&self, gamma: f64) -> f64 {
        (**self).active_share(gamma)
    }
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
    fn eval(
        &self,
        _q: &Vector<N>,
        d: &DistanceJet<N>,
    ) -> Result<Option<(f64, Vector<N>)>, FieldError> {
        let u = d.value - self.t_save;
        if u <= 0.0 || !u.is_finite() {
            return Ok(None);
        }
        let b = self.s_grad / u;
        Ok(Some((b, -(b / u) * d.gradient)))
    }

    fn safety_distance(&self) -> f64 {
        self.t_save
    }
}

/// A barrier multiplied by a smooth cutoff `χ(Γ)`: 1 up to `start`, 0 from `end` on, with the
/// quintic smoothstep between (C², decreasing), so the flow leaves the field untouched beyond
/// `end` and SDC keeps the skill's goal there (docs/method.md §3, fact 3).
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
    fn eval(
        &self,
        q: &Vector<N>,
        d: &DistanceJet<N>,
    ) -> Result<Option<(f64, Vector<N>)>, FieldError> {
        let (chi, dchi) = self.cutoff(d.value);
        if chi == 0.0 {
            return Ok(Some((0.0, Vector::<N>::zeros())));
        }
        Ok(self
            .inner
            .eval(q, d)?
            .map(|(b, db)| (b * chi, db * chi + (b * dchi) * d.gradient)))
    }

    fn safety_distance(&self) -> f64 {
        self.inner.safety_distance()
    }

    fn active_share(&self, gamma: f64) -> f64 {
        self.cutoff(gamma).0 * self.inner.active_share(gamma)
    }
}

/// The product of two barriers, `b = b₁ b₂` (docs/method.md §3: `b = b_inv · b_swept`), defined where
/// both factors are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Product<A, B>(pub A, pub B);

impl<const N: usize, A: Barrier<N>, B: Barrier<N>> Barrier<N> for Product<A, B> {
    fn eval(
        &self,
        q: &Vector<N>,
        d: &DistanceJet<N>,
    ) -> Result<Option<(f64, Vector<N>)>, FieldError> {
        let Some((a, da)) = self.0.eval(q, d)? else {
            return Ok(None);
        };
        if a == 0.0 && da == Vector::<N>::zeros() {
            // Cut off (compact support): the product vanishes with its gradient, whatever the
            // second factor; skip evaluating it.
            return Ok(Some((0.0, da)));
        }
        let Some((b, db)) = self.1.eval(q, d)? else {
            return Ok(None);
        };
        Ok(Some((a * b, da * b + db * a)))
    }

    fn safety_distance(&self) -> f64 {
        self.0.safety_distance().max(self.1.safety_distance())
    }

    fn active_share(&self, gamma: f64) -> f64 {
        self.0.active_share(gamma) * self.1.active_share(gamma)
    }
}

/// The swept factor (20)/(21): `½(1 − cos∠(f_c(q), ∇_q Γ(q)))`, 1 when the skill heads straight
/// at the obstacle, 0 when it heads straight away, so motion leaving an obstacle is not bent.
///
/// The gradient is the configuration-space gradient of a distance that decreases on approach
/// (scene SDF at a point robot, or the robot SDF's `∇_q`); in those terms the robot form (20)
/// and the scene form (21) are the same factor (decision 0009). Where the skill's speed falls
/// below `speed_floor` the cosine loses its meaning (at the goal it is undefined); the factor
/// blends smoothly to 1 there (the full barrier, the conservative side) with a C¹ smoothstep in
/// `‖f_c‖ / speed_floor`. Where `∇Γ = 0` the cosine is taken as 0 (the generator vanishes there
/// anyway). `∇_q` of the factor uses the skill's Jacobian and `∇²Γ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Swept<F> {
    /// The skill `f_c` whose direction is compared with the distance gradient.
    pub skill: F,
    /// Speed below which the factor blends to 1 (state units per second, > 0).
    pub speed_floor: f64,
}

impl<const N: usize, F: VectorField<N>> Barrier<N> for Swept<F> {
    fn eval(
        &self,
        q: &Vector<N>,
        d: &DistanceJet<N>,
    ) -> Result<Option<(f64, Vector<N>)>, FieldError> {
        let (f, df) = self.skill.velocity_and_jacobian(q)?;
        let speed = f.norm();
        let floor = self.speed_floor.max(f64::MIN_POSITIVE);
        // Blend weight w(speed): 0 at rest, 1 from the floor on, C¹ (cubic smoothstep).
        let (w, dw) = if speed >= floor {
            (1.0, 0.0)
        } else {
            let x = speed / floor;
            (x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x) / floor)
        };
        if w == 0.0 {
            return Ok(Some((1.0, Vector::<N>::zeros())));
        }
        let a = f / speed;
        let gnorm = d.gradient.norm();
        let (cos, dcos) = if gnorm > 0.0 {
            let n = d.gradient / gnorm;
            let c = a.dot(&n);
            // ∇(â·n̂) = D f_cᵀ (n̂ − c â)/‖f_c‖ + ∇²Γ (â − c n̂)/‖∇Γ‖.
            let dc = df.transpose() * ((n - c * a) / speed) + d.hessian * ((a - c * n) / gnorm);
            (c, dc)
        } else {
            (0.0, Vector::<N>::zeros())
        };
        let s = 0.5 * (1.0 - cos);
        let ds = -0.5 * dcos;
        // b = (1 − w) + w s,  ∇b = w ∇s + (s − 1) w'(‖f‖) D f_cᵀ â.
        let b = 1.0 - w + w * s;
        let db = ds * w + (df.transpose() * a) * ((s - 1.0) * dw);
        Ok(Some((b, db)))
    }

    fn safety_distance(&self) -> f64 {
        f64::NEG_INFINITY
    }
}
