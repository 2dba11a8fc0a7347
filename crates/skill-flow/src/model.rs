//! The weights of a flow skill and its allocation-free inference path: the coupling-layer map
//! `φ`, its inverse and Jacobian in closed form, the pulled-back velocity and its exact
//! Jacobian `Df` (docs/decisions/0018-flow-skill.md).

// The layer kernels index several parallel arrays by the same loop variable.
#![allow(clippy::needless_range_loop)]

use fields::{ContractiveSystem, Diffeomorphism, FieldError, Matrix, Vector, VectorField, fast};
use nalgebra::{Const, DimMin};

use crate::error::FlowSkillError;

/// The largest conditioner width the inference path holds on the stack.
pub const MAX_HIDDEN: usize = 256;

/// How physical states and times relate to the model's normalised ones:
/// `x_n = (x − goal) / scale`, `s = t / time_scale`; for the flow skill one unit of normalised
/// time is the mean demonstration duration.
pub use fields::Normalisation;

/// One affine coupling layer: the coordinates `fixed` pass unchanged and condition the
/// others, `z'_B = z_B ⊙ exp(s(z_A)) + t(z_A)` with `h = tanh(W₁ z_A + b₁)`,
/// `s = s_max tanh(W_s h + b_s)` and `t = W_t h + b_t`. Matrices are row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct CouplingLayer {
    /// Indices of the coordinates that pass unchanged (`A`).
    pub fixed: Vec<usize>,
    /// Indices of the coordinates that are scaled and shifted (`B`), the complement of `fixed`.
    pub moved: Vec<usize>,
    /// `W₁`: `hidden × |A|`.
    pub w1: Vec<f64>,
    /// `b₁`: `hidden`.
    pub b1: Vec<f64>,
    /// `W_s`: `|B| × hidden`.
    pub ws: Vec<f64>,
    /// `b_s`: `|B|`.
    pub bs: Vec<f64>,
    /// `W_t`: `|B| × hidden`.
    pub wt: Vec<f64>,
    /// `b_t`: `|B|`.
    pub bt: Vec<f64>,
}

/// Everything that defines a flow skill: what training produces and model files store.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowWeights {
    /// State dimension.
    pub dim: usize,
    /// Conditioner width (hidden units per layer).
    pub hidden: usize,
    /// Bound of every log-scale: `|s| ≤ s_max`.
    pub s_max: f64,
    /// The coupling layers, applied in order.
    pub layers: Vec<CouplingLayer>,
    /// The latent contraction rate `λ` per normalised time unit.
    pub rate: f64,
    /// The latent cruise speed `v₀ ≥ 0` (normalised units per normalised time): the latent
    /// field is `g(y) = −(v₀ / (‖y‖ + r_c) + λ) y`, nearly constant speed `v₀` far from the
    /// goal, braking within `r_c` of it (`v₀ = 0`: the linear field `−λ y`).
    pub speed: f64,
    /// The braking radius `r_c > 0` of the latent field.
    pub core: f64,
    /// The normalisation of states and time.
    pub normalisation: Normalisation,
}

impl FlowWeights {
    /// Checks every size, index set and value; the message names the first problem.
    pub fn validate(&self) -> Result<(), FlowSkillError> {
        let bad = |m: String| Err(FlowSkillError::InvalidModel(m));
        let (d, h) = (self.dim, self.hidden);
        if d < 2 {
            return bad(format!(
                "dimension {d}: a coupling flow needs at least 2 coordinates"
            ));
        }
        if h == 0 || h > MAX_HIDDEN {
            return bad(format!("hidden width {h} outside 1..={MAX_HIDDEN}"));
        }
        if !(self.s_max.is_finite() && self.s_max > 0.0) {
            return bad(format!(
                "s_max = {} must be finite and positive",
                self.s_max
            ));
        }
        if !(self.rate.is_finite() && self.rate > 0.0) {
            return bad(format!("rate = {} must be finite and positive", self.rate));
        }
        if !(self.speed.is_finite() && self.speed >= 0.0) {
            return bad(format!(
                "speed = {} must be finite and non-negative",
                self.speed
            ));
        }
        if !(self.core.is_finite() && self.core > 0.0) {
            return bad(format!("core = {} must be finite and positive", self.core));
        }
        let n = &self.normalisation;
        if n.goal.len() != d || n.goal.iter().any(|g| !g.is_finite()) {
            return bad(format!(
                "the goal must have {d} finite coordinates, found {:?}",
                n.goal
            ));
        }
        for (name, v) in [("scale", n.scale), ("time_scale", n.time_scale)] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!(
                    "normalisation {name} = {v} must be finite and positive"
                ));
            }
        }
        if self.layers.is_empty() {
            return bad("no coupling layers".into());
        }
        for (l, layer) in self.layers.iter().enumerate() {
            let (a, b) = (layer.fixed.len(), layer.moved.len());
            let mut seen = vec![false; d];
            for &i in layer.fixed.iter().chain(&layer.moved) {
                if i >= d || seen[i] {
                    return bad(format!(
                        "layer {l}: fixed {:?} and moved {:?} must partition 0..{d}",
                        layer.fixed, layer.moved
                    ));
                }
                seen[i] = true;
            }
            if a == 0 || b == 0 || a + b != d {
                return bad(format!(
                    "layer {l}: fixed {:?} and moved {:?} must partition 0..{d} into two non-empty sets",
                    layer.fixed, layer.moved
                ));
            }
            for (name, v, len) in [
                ("w1", &layer.w1, h * a),
                ("b1", &layer.b1, h),
                ("ws", &layer.ws, b * h),
                ("bs", &layer.bs, b),
                ("wt", &layer.wt, b * h),
                ("bt", &layer.bt, b),
            ] {
                if v.len() != len {
                    return bad(format!(
                        "layer {l}: {name} has {} values, expected {len}",
                        v.len()
                    ));
                }
                if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                    return bad(format!("layer {l}: {name}[{k}] = {} is not finite", v[k]));
                }
            }
        }
        Ok(())
    }
}

/// One coupling layer in the layout of the inference path.
#[derive(Debug, Clone, PartialEq)]
struct Layer<const D: usize> {
    fixed: [usize; D],
    moved: [usize; D],
    na: usize,
    nb: usize,
    w1: Vec<f64>,
    b1: Vec<f64>,
    ws: Vec<f64>,
    bs: Vec<f64>,
    wt: Vec<f64>,
    bt: Vec<f64>,
}

/// The conditioner's values at one input, on the stack.
struct Cond<const D: usize> {
    h: [f64; MAX_HIDDEN],
    th: [f64; D],
    e: [f64; D],
    t: [f64; D],
}

impl<const D: usize> Layer<D> {
    fn new(w: &CouplingLayer) -> Self {
        let mut fixed = [0; D];
        let mut moved = [0; D];
        fixed[..w.fixed.len()].copy_from_slice(&w.fixed);
        moved[..w.moved.len()].copy_from_slice(&w.moved);
        Self {
            fixed,
            moved,
            na: w.fixed.len(),
            nb: w.moved.len(),
            w1: w.w1.clone(),
            b1: w.b1.clone(),
            ws: w.ws.clone(),
            bs: w.bs.clone(),
            wt: w.wt.clone(),
            bt: w.bt.clone(),
        }
    }

    /// `h`, `tanh(a)`, `e^s` and `t` at the fixed coordinates of `z`.
    #[inline]
    fn conditioner(&self, z: &Vector<D>, hidden: usize, s_max: f64) -> Cond<D> {
        let mut c = Cond {
            h: [0.0; MAX_HIDDEN],
            th: [0.0; D],
            e: [0.0; D],
            t: [0.0; D],
        };
        let na = self.na;
        for k in 0..hidden {
            let row = &self.w1[k * na..(k + 1) * na];
            let mut u = self.b1[k];
            for (a, w) in row.iter().enumerate() {
                u += w * z[self.fixed[a]];
            }
            c.h[k] = fast::tanh(u);
        }
        for j in 0..self.nb {
            let (rs, rt) = (
                &self.ws[j * hidden..(j + 1) * hidden],
                &self.wt[j * hidden..(j + 1) * hidden],
            );
            let (mut a, mut t) = (self.bs[j], self.bt[j]);
            for k in 0..hidden {
                a += rs[k] * c.h[k];
                t += rt[k] * c.h[k];
            }
            c.th[j] = fast::tanh(a);
            c.e[j] = (s_max * c.th[j]).exp();
            c.t[j] = t;
        }
        c
    }

    /// Applies the layer to `z` in place; with `jac`, also `J ← L J` (`L` the layer's
    /// Jacobian at the old `z`); with `dir = (ż, J̇)`, also `ż ← L ż` and
    /// `J̇ ← L̇[ż] J + L J̇` (needs `jac`).
    #[inline]
    fn apply(
        &self,
        z: &mut Vector<D>,
        jac: Option<&mut Matrix<D>>,
        dir: Option<(&mut Vector<D>, &mut Matrix<D>)>,
        hidden: usize,
        s_max: f64,
    ) {
        let c = self.conditioner(z, hidden, s_max);
        let (na, nb) = (self.na, self.nb);
        if let Some(jac) = jac {
            // P = W_s diag(h') W₁ and T = W_t diag(h') W₁ (|B| × |A|); S = diag(c) P with
            // c = s_max (1 − tanh² a), so ∂s/∂z_A = S and ∂t/∂z_A = T.
            let mut p = [[0.0; D]; D];
            let mut tm = [[0.0; D]; D];
            for k in 0..hidden {
                let hp = 1.0 - c.h[k] * c.h[k];
                let row = &self.w1[k * na..(k + 1) * na];
                for j in 0..nb {
                    let (cs, ct) = (self.ws[j * hidden + k] * hp, self.wt[j * hidden + k] * hp);
                    for a in 0..na {
                        p[j][a] += cs * row[a];
                        tm[j][a] += ct * row[a];
                    }
                }
            }
            let mut lba = [[0.0; D]; D];
            let mut cj = [0.0; D];
            for j in 0..nb {
                cj[j] = s_max * (1.0 - c.th[j] * c.th[j]);
                let zb = z[self.moved[j]];
                for a in 0..na {
                    lba[j][a] = zb * c.e[j] * cj[j] * p[j][a] + tm[j][a];
                }
            }
            if let Some((zd, jd)) = dir {
                // Directional derivatives along ż of the conditioner and of L.
                let mut hd = [0.0; MAX_HIDDEN];
                for (k, hdk) in hd.iter_mut().enumerate().take(hidden) {
                    let row = &self.w1[k * na..(k + 1) * na];
                    let mut ud = 0.0;
                    for a in 0..na {
                        ud += row[a] * zd[self.fixed[a]];
                    }
                    *hdk = (1.0 - c.h[k] * c.h[k]) * ud;
                }
                // Ṗ = W_s diag(ḣ') W₁, Ṫ = W_t diag(ḣ') W₁ with ḣ' = −2 h ḣ.
                let mut pd = [[0.0; D]; D];
                let mut td = [[0.0; D]; D];
                for k in 0..hidden {
                    let hpd = -2.0 * c.h[k] * hd[k];
                    let row = &self.w1[k * na..(k + 1) * na];
                    for j in 0..nb {
                        let (cs, ct) =
                            (self.ws[j * hidden + k] * hpd, self.wt[j * hidden + k] * hpd);
                        for a in 0..na {
                            pd[j][a] += cs * row[a];
                            td[j][a] += ct * row[a];
                        }
                    }
                }
                let old_zd = *zd;
                for j in 0..nb {
                    let (rs, rt) = (
                        &self.ws[j * hidden..(j + 1) * hidden],
                        &self.wt[j * hidden..(j + 1) * hidden],
                    );
                    let (mut ad, mut tdot) = (0.0, 0.0);
                    for k in 0..hidden {
                        ad += rs[k] * hd[k];
                        tdot += rt[k] * hd[k];
                    }
                    let sd = cj[j] * ad;
                    let ed = c.e[j] * sd;
                    let b = self.moved[j];
                    let (zb, zbd) = (z[b], old_zd[b]);
                    // J̇'_B = ė J_B + Σ_a L̇_BA J_A + e J̇_B + Σ_a L_BA J̇_A.
                    let mut new_jd = jd.row(b) * c.e[j] + jac.row(b) * ed;
                    for a in 0..na {
                        let sdot = -2.0 * c.th[j] * sd * p[j][a] + cj[j] * pd[j][a];
                        let ldot = (zbd * c.e[j] + zb * ed) * cj[j] * p[j][a]
                            + zb * c.e[j] * sdot
                            + td[j][a];
                        let ia = self.fixed[a];
                        new_jd += jac.row(ia) * ldot + jd.row(ia) * lba[j][a];
                    }
                    jd.set_row(b, &new_jd);
                    zd[b] = c.e[j] * zbd + zb * ed + tdot;
                }
            }
            for j in 0..nb {
                let b = self.moved[j];
                let mut new_row = jac.row(b) * c.e[j];
                for a in 0..na {
                    new_row += jac.row(self.fixed[a]) * lba[j][a];
                }
                jac.set_row(b, &new_row);
            }
        }
        for j in 0..nb {
            let b = self.moved[j];
            z[b] = z[b] * c.e[j] + c.t[j];
        }
    }

    /// The inverse of the layer, in place.
    #[inline]
    fn invert(&self, z: &mut Vector<D>, hidden: usize, s_max: f64) {
        let c = self.conditioner(z, hidden, s_max);
        for j in 0..self.nb {
            let b = self.moved[j];
            z[b] = (z[b] - c.t[j]) / c.e[j];
        }
    }
}

/// The learned diffeomorphism `φ(x) = Φ((x − x*) / σ) − Φ(0)` of ℝᴰ (`Φ` the composition of
/// the coupling layers, `x*` the goal, `σ` the length scale), so the goal maps to the latent
/// origin. As a [`Diffeomorphism`], `forward` is `φ` (state → latent) and `inverse` is `φ⁻¹`.
#[derive(Debug, Clone, PartialEq)]
pub struct CouplingMap<const D: usize> {
    layers: Vec<Layer<D>>,
    hidden: usize,
    s_max: f64,
    goal: Vector<D>,
    scale: f64,
    origin: Vector<D>,
}

fn check_finite<const D: usize>(x: &Vector<D>) -> Result<(), FieldError> {
    if x.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(FieldError::NonFiniteInput)
    }
}

fn finite_or<const D: usize, const C: usize>(
    m: nalgebra::SMatrix<f64, D, C>,
    what: &'static str,
) -> Result<nalgebra::SMatrix<f64, D, C>, FieldError> {
    if m.iter().all(|v| v.is_finite()) {
        Ok(m)
    } else {
        Err(FieldError::NonFiniteOutput { what })
    }
}

impl<const D: usize> CouplingMap<D> {
    /// Builds the map from validated weights of dimension `D`.
    pub fn new(weights: &FlowWeights) -> Result<Self, FlowSkillError> {
        weights.validate()?;
        if weights.dim != D {
            return Err(FlowSkillError::InvalidModel(format!(
                "weights of dimension {} loaded as dimension {D}",
                weights.dim
            )));
        }
        let mut map = Self {
            layers: weights.layers.iter().map(Layer::new).collect(),
            hidden: weights.hidden,
            s_max: weights.s_max,
            goal: Vector::<D>::from_column_slice(&weights.normalisation.goal),
            scale: weights.normalisation.scale,
            origin: Vector::<D>::zeros(),
        };
        map.origin = map.raw_forward(Vector::<D>::zeros());
        Ok(map)
    }

    /// Number of coupling layers.
    pub fn depth(&self) -> usize {
        self.layers.len()
    }

    /// The goal `x*` (maps to the latent origin).
    pub fn goal(&self) -> Vector<D> {
        self.goal
    }

    /// The length scale `σ`.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    fn raw_forward(&self, mut z: Vector<D>) -> Vector<D> {
        for l in &self.layers {
            l.apply(&mut z, None, None, self.hidden, self.s_max);
        }
        z
    }

    /// `Φ(x_n) − Φ(0)` and `J_Φ(x_n)` in normalised coordinates.
    pub(crate) fn normalised_with_jacobian(&self, xn: &Vector<D>) -> (Vector<D>, Matrix<D>) {
        let mut z = *xn;
        let mut j = Matrix::<D>::identity();
        for l in &self.layers {
            l.apply(&mut z, Some(&mut j), None, self.hidden, self.s_max);
        }
        (z - self.origin, j)
    }

    /// `J_Φ(x_n)` and its derivative `J̇ = Σ_k v_k ∂J_Φ/∂x_k` along `v` (normalised
    /// coordinates).
    pub(crate) fn normalised_jacobian_derivative(
        &self,
        xn: &Vector<D>,
        v: &Vector<D>,
    ) -> (Matrix<D>, Matrix<D>) {
        let mut z = *xn;
        let mut j = Matrix::<D>::identity();
        let mut zd = *v;
        let mut jd = Matrix::<D>::zeros();
        for l in &self.layers {
            l.apply(
                &mut z,
                Some(&mut j),
                Some((&mut zd, &mut jd)),
                self.hidden,
                self.s_max,
            );
        }
        (j, jd)
    }

    pub(crate) fn normalise(&self, x: &Vector<D>) -> Vector<D> {
        (x - self.goal) / self.scale
    }

    /// `φ(x)`.
    pub fn latent(&self, x: &Vector<D>) -> Result<Vector<D>, FieldError> {
        check_finite(x)?;
        finite_or(
            self.raw_forward(self.normalise(x)) - self.origin,
            "the latent state",
        )
    }

    /// `φ⁻¹(y)`, layer by layer in closed form.
    pub fn state(&self, y: &Vector<D>) -> Result<Vector<D>, FieldError> {
        check_finite(y)?;
        let mut z = y + self.origin;
        for l in self.layers.iter().rev() {
            l.invert(&mut z, self.hidden, self.s_max);
        }
        finite_or(self.goal + z * self.scale, "the inverse map")
    }

    /// `φ(x)` and `J_φ(x)`.
    pub fn latent_with_jacobian(
        &self,
        x: &Vector<D>,
    ) -> Result<(Vector<D>, Matrix<D>), FieldError> {
        check_finite(x)?;
        let (y, j) = self.normalised_with_jacobian(&self.normalise(x));
        Ok((
            finite_or(y, "the latent state")?,
            finite_or(j / self.scale, "the map's Jacobian")?,
        ))
    }

    /// `J_φ(x)` and its derivative along `v`, `J̇ = Σ_k v_k ∂J_φ/∂x_k` (what the generalised
    /// Jacobian `(J̇ + J Df) J⁻¹` of the contraction argument needs).
    pub fn jacobian_and_derivative(
        &self,
        x: &Vector<D>,
        v: &Vector<D>,
    ) -> Result<(Matrix<D>, Matrix<D>), FieldError> {
        check_finite(x)?;
        check_finite(v)?;
        let (j, jd) = self.normalised_jacobian_derivative(&self.normalise(x), &(v / self.scale));
        Ok((
            finite_or(j / self.scale, "the map's Jacobian")?,
            finite_or(jd / self.scale, "the derivative of the map's Jacobian")?,
        ))
    }
}

impl<const D: usize> Diffeomorphism<D> for CouplingMap<D> {
    fn forward(&self, x: &Vector<D>) -> Result<Vector<D>, FieldError> {
        self.latent(x)
    }

    fn inverse(&self, y: &Vector<D>) -> Result<Vector<D>, FieldError> {
        self.state(y)
    }

    fn jacobian(&self, x: &Vector<D>) -> Result<Matrix<D>, FieldError> {
        Ok(self.latent_with_jacobian(x)?.1)
    }

    fn forward_with_jacobian(&self, x: &Vector<D>) -> Result<(Vector<D>, Matrix<D>), FieldError> {
        self.latent_with_jacobian(x)
    }
}

/// The latent field `g(y) = −k(‖y‖) y`, `k(r) = v₀ / (r + r_c) + λ`, with its Jacobian
/// `Dg = −k I + v₀ y yᵀ / (r (r + r_c)²)`, whose eigenvalues are `−k` across `y` and
/// `−λ − v₀ r_c / (r + r_c)²` along it: both `≤ −λ` (decision 0018).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatentField {
    /// `λ` (per normalised time unit).
    pub rate: f64,
    /// `v₀`.
    pub speed: f64,
    /// `r_c`.
    pub core: f64,
}

impl LatentField {
    /// `g(y)`.
    #[inline]
    pub fn velocity<const D: usize>(&self, y: &Vector<D>) -> Vector<D> {
        y * -(self.speed / (y.norm() + self.core) + self.rate)
    }

    /// `Dg(y)`.
    #[inline]
    pub fn jacobian<const D: usize>(&self, y: &Vector<D>) -> Matrix<D> {
        let r = y.norm();
        let rc = r + self.core;
        let mut dg = Matrix::<D>::identity() * -(self.speed / rc + self.rate);
        if r > 0.0 {
            dg += y * y.transpose() * (self.speed / (r * rc * rc));
        }
        dg
    }
}

/// A skill contractive by construction: `f(x) = J_φ(x)⁻¹ g(φ(x))` with the latent field `g`
/// of [`LatentField`]. It contracts at rate `λ` in the metric `M(x) = J_φ(x)ᵀ J_φ(x)`
/// (decision 0018), and its Jacobian `Df = J_φ⁻¹ (Dg J_φ − J̇_φ[f])` is exact.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowSkill<const D: usize> {
    map: CouplingMap<D>,
    /// The latent field, per normalised time unit.
    latent: LatentField,
    time_scale: f64,
}

impl<const D: usize> FlowSkill<D>
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    /// Builds the skill from validated weights of dimension `D`.
    pub fn new(weights: &FlowWeights) -> Result<Self, FlowSkillError> {
        Ok(Self {
            map: CouplingMap::new(weights)?,
            latent: LatentField {
                rate: weights.rate,
                speed: weights.speed,
                core: weights.core,
            },
            time_scale: weights.normalisation.time_scale,
        })
    }

    /// The learned diffeomorphism `φ`.
    pub fn map(&self) -> &CouplingMap<D> {
        &self.map
    }

    /// The latent contraction rate `λ` in 1/s.
    pub fn rate(&self) -> f64 {
        self.latent.rate / self.time_scale
    }

    /// The latent field (per normalised time unit).
    pub fn latent_field(&self) -> LatentField {
        self.latent
    }

    /// Velocity in normalised units at the normalised state `xn`, with `J_Φ(xn)`.
    fn normalised_velocity(&self, xn: &Vector<D>) -> Result<(Vector<D>, Matrix<D>), FieldError> {
        let (y, j) = self.map.normalised_with_jacobian(xn);
        let v = j
            .lu()
            .solve(&self.latent.velocity(&y))
            .ok_or(FieldError::Singular {
                what: "the flow skill's Jacobian",
            })?;
        Ok((v, j))
    }
}

impl<const D: usize> VectorField<D> for FlowSkill<D>
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    fn velocity(&self, x: &Vector<D>) -> Result<Vector<D>, FieldError> {
        check_finite(x)?;
        let (v, _) = self.normalised_velocity(&self.map.normalise(x))?;
        finite_or(
            v * (self.map.scale / self.time_scale),
            "the flow skill's velocity",
        )
    }

    fn jacobian(&self, x: &Vector<D>) -> Result<Matrix<D>, FieldError> {
        Ok(self.velocity_and_jacobian(x)?.1)
    }

    fn velocity_and_jacobian(&self, x: &Vector<D>) -> Result<(Vector<D>, Matrix<D>), FieldError> {
        check_finite(x)?;
        let xn = self.map.normalise(x);
        let (y, j) = self.map.normalised_with_jacobian(&xn);
        let lu = j.lu();
        let singular = FieldError::Singular {
            what: "the flow skill's Jacobian",
        };
        let v = lu
            .solve(&self.latent.velocity(&y))
            .ok_or(singular.clone())?;
        let (_, jd) = self.map.normalised_jacobian_derivative(&xn, &v);
        // Df_n = J⁻¹ (Dg J − J̇[f]); physical time divides by the time scale (lengths cancel).
        let m = lu
            .solve(&(self.latent.jacobian(&y) * j - jd))
            .ok_or(singular)?;
        let df = m / self.time_scale;
        Ok((
            finite_or(
                v * (self.map.scale / self.time_scale),
                "the flow skill's velocity",
            )?,
            finite_or(df, "the flow skill's Jacobian")?,
        ))
    }
}

impl<const D: usize> ContractiveSystem<D> for FlowSkill<D>
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    fn attractor(&self) -> Vector<D> {
        self.map.goal
    }

    fn claimed_rate(&self) -> Option<f64> {
        Some(self.rate())
    }

    /// `J_φ(x)ᵀ J_φ(x)`; the identity where the map cannot be evaluated (non-finite `x`).
    fn metric(&self, x: &Vector<D>) -> Matrix<D> {
        match self.map.latent_with_jacobian(x) {
            Ok((_, j)) => j.transpose() * j,
            Err(_) => Matrix::<D>::identity(),
        }
    }

    /// `Θ = J_φ(x)` and `Θ̇ = J̇_φ` along `v`.
    fn metric_factor(
        &self,
        x: &Vector<D>,
        v: &Vector<D>,
    ) -> Result<(Matrix<D>, Matrix<D>), FieldError> {
        self.map.jacobian_and_derivative(x, v)
    }
}
