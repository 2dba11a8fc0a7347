//! The core traits: distance fields, vector fields, contractive systems, diffeomorphisms and
//! modulations, plus the two adapters that turn a map or a modulation into a vector field.

use nalgebra::{Const, DimMin};

use crate::error::FieldError;
use crate::fd;
use crate::{Matrix, Vector};

/// A signed distance field: negative inside the shape, positive outside.
///
/// The one required method returns value and gradient together, in the field's own frame.
/// Gradients are not assumed to be unit vectors (learned fields rarely are). Evaluation is total:
/// every finite point has a finite value and gradient; where the gradient is not defined (a point
/// equidistant from several nearest features, such as a circle's centre) implementations say in
/// their docs which one-sided choice they return.
pub trait DistanceField<const D: usize> {
    /// Signed distance and its gradient at `p`.
    fn distance_and_gradient(&self, p: &Vector<D>) -> (f64, Vector<D>);

    /// Signed distance at `p`.
    fn distance(&self, p: &Vector<D>) -> f64 {
        self.distance_and_gradient(p).0
    }

    /// Signed distances at many points, written into `out` (same length as `points`).
    fn distances_into(&self, points: &[Vector<D>], out: &mut [f64]) -> Result<(), FieldError> {
        if out.len() != points.len() {
            return Err(FieldError::LengthMismatch {
                expected: points.len(),
                found: out.len(),
            });
        }
        for (o, p) in out.iter_mut().zip(points) {
            *o = self.distance(p);
        }
        Ok(())
    }

    /// Signed distances and gradients at many points, written into caller-owned slices.
    fn distances_and_gradients_into(
        &self,
        points: &[Vector<D>],
        values: &mut [f64],
        gradients: &mut [Vector<D>],
    ) -> Result<(), FieldError> {
        for len in [values.len(), gradients.len()] {
            if len != points.len() {
                return Err(FieldError::LengthMismatch {
                    expected: points.len(),
                    found: len,
                });
            }
        }
        for ((p, v), g) in points.iter().zip(values).zip(gradients) {
            (*v, *g) = self.distance_and_gradient(p);
        }
        Ok(())
    }
}

/// A distance field with second derivatives (needed by flow Jacobians).
pub trait DistanceFieldHessian<const D: usize>: DistanceField<D> {
    /// Value, gradient and Hessian at `p`.
    fn distance_gradient_hessian(&self, p: &Vector<D>) -> (f64, Vector<D>, Matrix<D>);

    /// The Hessian at `p`.
    fn hessian(&self, p: &Vector<D>) -> Matrix<D> {
        self.distance_gradient_hessian(p).2
    }
}

impl<const D: usize, T: DistanceField<D> + ?Sized> DistanceField<D> for &T {
    fn distance_and_gradient(&self, p: &Vector<D>) -> (f64, Vector<D>) {
        (**self).distance_and_gradient(p)
    }
}

impl<const D: usize, T: DistanceFieldHessian<D> + ?Sized> DistanceFieldHessian<D> for &T {
    fn distance_gradient_hessian(&self, p: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        (**self).distance_gradient_hessian(p)
    }
}

impl<const D: usize, T: DistanceField<D> + ?Sized> DistanceField<D> for Box<T> {
    fn distance_and_gradient(&self, p: &Vector<D>) -> (f64, Vector<D>) {
        (**self).distance_and_gradient(p)
    }
}

/// A field scaled uniformly about its frame origin: `Γ_s(p) = s Γ(p / s)`, again a distance
/// (fit a shape once at unit size, then place it at any size with [`crate::Placed2`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaled<F> {
    /// The field at unit size.
    pub field: F,
    /// The scale `s > 0`.
    pub scale: f64,
}

impl<const D: usize, F: DistanceField<D>> DistanceField<D> for Scaled<F> {
    fn distance_and_gradient(&self, p: &Vector<D>) -> (f64, Vector<D>) {
        let (d, g) = self.field.distance_and_gradient(&(p / self.scale));
        (self.scale * d, g)
    }
}

impl<const D: usize, F: DistanceFieldHessian<D>> DistanceFieldHessian<D> for Scaled<F> {
    fn distance_gradient_hessian(&self, p: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        let (d, g, h) = self.field.distance_gradient_hessian(&(p / self.scale));
        (self.scale * d, g, h / self.scale)
    }
}

/// Several obstacles as one field: `Γ(p) = min_k Γ_k(p)`, the exact distance to the union
/// outside every part (inside, where parts overlap, it is the deepest part's value), with the
/// gradient and Hessian of the part that attains the minimum. Where two parts tie (the
/// bisector between two obstacles) the gradient jumps; the first part in the list wins there.
/// Queries do not allocate.
#[derive(Debug, Clone, PartialEq)]
pub struct Union<F> {
    parts: Vec<F>,
}

impl<F> Union<F> {
    /// The union of `parts` (at least one).
    pub fn new(parts: Vec<F>) -> Result<Self, crate::GeometryError> {
        if parts.is_empty() {
            return Err(crate::GeometryError::InvalidParameter {
                shape: "union",
                name: "parts",
                value: 0.0,
                requirement: "at least one field",
            });
        }
        Ok(Self { parts })
    }

    /// The parts, in the order given.
    pub fn parts(&self) -> &[F] {
        &self.parts
    }
}

impl<F> Union<F> {
    /// The index of the part nearest to `p` (the first one on a tie) and its value and gradient.
    pub fn nearest<const D: usize>(&self, p: &Vector<D>) -> (usize, f64, Vector<D>)
    where
        F: DistanceField<D>,
    {
        let (mut best, (mut d, mut g)) = (0, self.parts[0].distance_and_gradient(p));
        for (k, part) in self.parts.iter().enumerate().skip(1) {
            let (dk, gk) = part.distance_and_gradient(p);
            if dk < d {
                (best, d, g) = (k, dk, gk);
            }
        }
        (best, d, g)
    }
}

impl<const D: usize, F: DistanceField<D>> DistanceField<D> for Union<F> {
    fn distance_and_gradient(&self, p: &Vector<D>) -> (f64, Vector<D>) {
        let (_, d, g) = self.nearest(p);
        (d, g)
    }
}

impl<const D: usize, F: DistanceFieldHessian<D>> DistanceFieldHessian<D> for Union<F> {
    fn distance_gradient_hessian(&self, p: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        let mut best = self.parts[0].distance_gradient_hessian(p);
        for part in &self.parts[1..] {
            let next = part.distance_gradient_hessian(p);
            if next.0 < best.0 {
                best = next;
            }
        }
        best
    }
}

/// The distance between a robot at configuration `q` and its surroundings, with derivatives
/// with respect to `q` (docs/method.md §3: the flow of the SDF diffeomorphic transform runs in
/// configuration space).
///
/// The 2-D point robot is the scene's field evaluated at the point ([`PointRobot`]); an
/// articulated robot gives its distance field against the nearest scene point.
///
/// Its methods end in `_q` so that a type that is both a [`DistanceField`] and a
/// `ConfigDistanceField` never has two methods of one name.
pub trait ConfigDistanceField<const N: usize> {
    /// `Γ(q)`, `∇_q Γ(q)` and `∇²_q Γ(q)`.
    fn distance_grad_hess_q(&self, q: &Vector<N>) -> (f64, Vector<N>, Matrix<N>);

    /// `Γ(q)` and `∇_q Γ(q)` (override when the Hessian is expensive).
    fn distance_and_grad_q(&self, q: &Vector<N>) -> (f64, Vector<N>) {
        let (d, g, _) = self.distance_grad_hess_q(q);
        (d, g)
    }
}

/// A point robot: its configuration is a point of the scene, its distance the scene field's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointRobot<F>(pub F);

impl<const D: usize, F: DistanceFieldHessian<D>> ConfigDistanceField<D> for PointRobot<F> {
    fn distance_grad_hess_q(&self, q: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        self.0.distance_gradient_hessian(q)
    }

    fn distance_and_grad_q(&self, q: &Vector<D>) -> (f64, Vector<D>) {
        self.0.distance_and_gradient(q)
    }
}

impl<const N: usize, T: ConfigDistanceField<N> + ?Sized> ConfigDistanceField<N> for &T {
    fn distance_grad_hess_q(&self, q: &Vector<N>) -> (f64, Vector<N>, Matrix<N>) {
        (**self).distance_grad_hess_q(q)
    }

    fn distance_and_grad_q(&self, q: &Vector<N>) -> (f64, Vector<N>) {
        (**self).distance_and_grad_q(q)
    }
}

/// An autonomous vector field `ẋ = f(x)`.
///
/// Evaluation returns a `Result` because composed fields (a base field pulled back through a
/// flow that can reach its barrier, say) can fail at some states; plain fields always succeed.
pub trait VectorField<const D: usize> {
    /// The velocity at `x`.
    fn velocity(&self, x: &Vector<D>) -> Result<Vector<D>, FieldError>;

    /// The Jacobian `∂f/∂x` at `x`. The provided method uses central finite differences
    /// ([`fd::jacobian_result`]); fields with an analytic Jacobian override it.
    fn jacobian(&self, x: &Vector<D>) -> Result<Matrix<D>, FieldError> {
        fd::jacobian_result(|y| self.velocity(y), x, fd::default_step(x))
    }

    /// The velocity and the Jacobian at `x` together. The provided method calls
    /// [`VectorField::velocity`] and [`VectorField::jacobian`]; fields that get both from one
    /// pass (a network's forward-mode derivative) override it.
    fn velocity_and_jacobian(&self, x: &Vector<D>) -> Result<(Vector<D>, Matrix<D>), FieldError> {
        Ok((self.velocity(x)?, self.jacobian(x)?))
    }
}

impl<const D: usize, T: VectorField<D> + ?Sized> VectorField<D> for &T {
    fn velocity(&self, x: &Vector<D>) -> Result<Vector<D>, FieldError> {
        (**self).velocity(x)
    }
    fn jacobian(&self, x: &Vector<D>) -> Result<Matrix<D>, FieldError> {
        (**self).jacobian(x)
    }
    fn velocity_and_jacobian(&self, x: &Vector<D>) -> Result<(Vector<D>, Matrix<D>), FieldError> {
        (**self).velocity_and_jacobian(x)
    }
}

/// A field whose velocity at one point is already known: `velocity(at)` returns `value` without
/// evaluating `field`; everywhere else, and for the Jacobian, it is `field`. A controller that
/// needs the skill at the state twice in one step (for its own output and inside a method that
/// takes the skill as a field) evaluates it once. `value` must be `field.velocity(at)`; the
/// match is exact (bit for bit), so no other point is served from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KnownAt<const D: usize, F> {
    /// The field.
    pub field: F,
    /// The point whose velocity is known.
    pub at: Vector<D>,
    /// `field.velocity(at)`.
    pub value: Vector<D>,
}

impl<const D: usize, F: VectorField<D>> KnownAt<D, F> {
    /// Evaluates `field` at `at` once and remembers it.
    pub fn new(field: F, at: Vector<D>) -> Result<Self, FieldError> {
        let value = field.velocity(&at)?;
        Ok(Self { field, at, value })
    }
}

impl<const D: usize, F> KnownAt<D, F> {
    fn is_at(&self, x: &Vector<D>) -> bool {
        x.iter()
            .zip(self.at.iter())
            .all(|(a, b)| a.to_bits() == b.to_bits())
    }
}

impl<const D: usize, F: VectorField<D>> VectorField<D> for KnownAt<D, F> {
    fn velocity(&self, x: &Vector<D>) -> Result<Vector<D>, FieldError> {
        if self.is_at(x) {
            Ok(self.value)
        } else {
            self.field.velocity(x)
        }
    }
    fn jacobian(&self, x: &Vector<D>) -> Result<Matrix<D>, FieldError> {
        self.field.jacobian(x)
    }
    fn velocity_and_jacobian(&self, x: &Vector<D>) -> Result<(Vector<D>, Matrix<D>), FieldError> {
        if self.is_at(x) {
            Ok((self.value, self.field.jacobian(x)?))
        } else {
            self.field.velocity_and_jacobian(x)
        }
    }
}

/// A vector field that claims to be contractive: it has a single attractor and, in the metric
/// it names, the symmetric part of its Jacobian is negative definite.
///
/// The claim is a hypothesis: the contraction audit measures whether the implemented field
/// really satisfies it.
pub trait ContractiveSystem<const D: usize>: VectorField<D> {
    /// The equilibrium all trajectories converge to.
    fn attractor(&self) -> Vector<D>;

    /// The contraction rate `c > 0` claimed by construction (`‖δx(t)‖ ≤ e^{−ct}‖δx(0)‖` in the
    /// metric), if the construction gives one.
    fn claimed_rate(&self) -> Option<f64>;

    /// The contraction metric `M(x)` (identity unless the system says otherwise).
    fn metric(&self, _x: &Vector<D>) -> Matrix<D> {
        Matrix::<D>::identity()
    }

    /// A factor `Θ(x)` of the metric (`M = ΘᵀΘ`) and its derivative along `v`,
    /// `Θ̇ = Σ_k v_k ∂Θ/∂x_k`: what the generalised Jacobian `(Θ̇ + Θ Df) Θ⁻¹` of the
    /// contraction audit needs (its symmetric part ≤ −c is contraction at rate `c` in `M`).
    /// Identity and zero by default, matching the default [`ContractiveSystem::metric`];
    /// systems with their own metric override both.
    fn metric_factor(
        &self,
        _x: &Vector<D>,
        _v: &Vector<D>,
    ) -> Result<(Matrix<D>, Matrix<D>), FieldError> {
        Ok((Matrix::<D>::identity(), Matrix::<D>::zeros()))
    }
}

/// A diffeomorphism `ψ` with its inverse and Jacobian. Flows can fail (reach a barrier), so
/// every method returns a `Result`.
pub trait Diffeomorphism<const D: usize> {
    /// `ψ(y)`.
    fn forward(&self, y: &Vector<D>) -> Result<Vector<D>, FieldError>;

    /// `ψ⁻¹(x)`.
    fn inverse(&self, x: &Vector<D>) -> Result<Vector<D>, FieldError>;

    /// The Jacobian `J_ψ(y) = ∂ψ/∂y`.
    fn jacobian(&self, y: &Vector<D>) -> Result<Matrix<D>, FieldError>;

    /// `ψ(y)` and `J_ψ(y)` together (maps that compute both at once override this).
    fn forward_with_jacobian(&self, y: &Vector<D>) -> Result<(Vector<D>, Matrix<D>), FieldError> {
        Ok((self.forward(y)?, self.jacobian(y)?))
    }
}

/// `A v = f` by LU (never an explicit inverse), the solve of every pullback and coordinate
/// change: `Singular { what: matrix }` if `A` is singular, `NonFiniteOutput { what: output }`
/// if `v` is not finite.
pub fn solve<const D: usize>(
    a: &Matrix<D>,
    f: &Vector<D>,
    matrix: &'static str,
    output: &'static str,
) -> Result<Vector<D>, FieldError>
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    let v = a
        .lu()
        .solve(f)
        .ok_or(FieldError::Singular { what: matrix })?;
    if v.iter().all(|x| x.is_finite()) {
        Ok(v)
    } else {
        Err(FieldError::NonFiniteOutput { what: output })
    }
}

/// The pullback of a base field through a diffeomorphism: `ẏ = J_ψ(y)⁻¹ f(ψ(y))`.
///
/// If `x(t)` solves `ẋ = f(x)` then `y(t) = ψ⁻¹(x(t))` solves the pullback, so the pullback of
/// a contractive field is contractive in the metric `J_ψᵀ J_ψ`.
#[derive(Debug, Clone)]
pub struct Pullback<F, P> {
    /// The base field `f`.
    pub base: F,
    /// The map `ψ`.
    pub map: P,
}

impl<const D: usize, F: VectorField<D>, P: Diffeomorphism<D>> VectorField<D> for Pullback<F, P>
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    fn velocity(&self, y: &Vector<D>) -> Result<Vector<D>, FieldError> {
        if !y.iter().all(|v| v.is_finite()) {
            return Err(FieldError::NonFiniteInput);
        }
        let (x, j) = self.map.forward_with_jacobian(y)?;
        let f = self.base.velocity(&x)?;
        solve(
            &j,
            &f,
            "the diffeomorphism's Jacobian",
            "the pulled-back velocity",
        )
    }
}

/// A modulation maps a state and the base velocity there to a modulated velocity
/// (modulation matrices, potential fields, friction, differential coordinate changes).
pub trait Modulation<const D: usize> {
    /// The modulated velocity at `x`, given the base velocity `base_velocity = f_c(x)`.
    fn modulate(&self, x: &Vector<D>, base_velocity: &Vector<D>) -> Result<Vector<D>, FieldError>;
}

/// A base field followed by a modulation, as one vector field: `f_m(x) = M(x, f_c(x))`.
#[derive(Debug, Clone)]
pub struct Modulated<F, M> {
    /// The base field `f_c`.
    pub base: F,
    /// The modulation.
    pub modulation: M,
}

impl<F, M> Modulated<F, M> {
    /// Base and modulated velocity at `x`, as `(f_c, f_m)` (what the VM metric compares).
    pub fn velocities<const D: usize>(
        &self,
        x: &Vector<D>,
    ) -> Result<(Vector<D>, Vector<D>), FieldError>
    where
        F: VectorField<D>,
        M: Modulation<D>,
    {
        let fc = self.base.velocity(x)?;
        let fm = self.modulation.modulate(x, &fc)?;
        Ok((fc, fm))
    }
}

impl<const D: usize, F: VectorField<D>, M: Modulation<D>> VectorField<D> for Modulated<F, M> {
    fn velocity(&self, x: &Vector<D>) -> Result<Vector<D>, FieldError> {
        Ok(self.velocities(x)?.1)
    }
}
