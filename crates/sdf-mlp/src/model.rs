//! The network's weights and the fast inference path: value, gradient and Hessian by
//! forward-mode propagation on the stack (no allocation, no training graph).

use fields::simd::Isa;
use fields::{DistanceField, DistanceFieldHessian, Matrix, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::MlpError;

/// The widest layer the inference path supports (work arrays live on the stack; the paper's
/// hourglass is at most 128 wide).
pub const MAX_WIDTH: usize = 128;

/// The hidden-layer activation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Activation {
    /// `max(0, z)`, as in the paper. Its second derivative is zero almost everywhere, so the
    /// tension loss vanishes and the field's Hessian is zero.
    Relu,
    /// `softplus_β(z) = ln(1 + e^{βz}) / β`: smooth, tends to ReLU as `β → ∞`.
    Softplus {
        /// Sharpness `β > 0`.
        beta: f64,
    },
}

impl Activation {
    /// `σ(z)`, `σ'(z)`, `σ''(z)`.
    #[inline(always)]
    pub fn eval(self, z: f64) -> (f64, f64, f64) {
        match self {
            Self::Relu => {
                if z > 0.0 {
                    (z, 1.0, 0.0)
                } else {
                    (0.0, 0.0, 0.0)
                }
            }
            Self::Softplus { beta } => {
                // One exponential serves all three: e = exp(−|βz|), from the branch-free
                // polynomials (clamped where e^y underflows anyway: e^−700 ≈ 1e-304).
                let y = beta * z;
                let e = fields::fast::exp_non_positive((-y.abs()).max(-700.0));
                let s = y.max(0.0) + fields::fast::ln_1p_unit(e);
                let r = 1.0 / (1.0 + e);
                let s1 = if y >= 0.0 { r } else { e * r };
                (s / beta, s1, beta * s1 * (1.0 - s1))
            }
        }
    }
}

/// One dense layer `y = W x + b`, `W` row-major (`rows × cols`).
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    /// Output width.
    pub rows: usize,
    /// Input width.
    pub cols: usize,
    /// `rows × cols` weights, row-major.
    pub weight: Vec<f64>,
    /// `rows` biases.
    pub bias: Vec<f64>,
}

/// Everything that defines a network SDF: `Γ(x) = s · N((x − c) / s)` with `N` the MLP
/// (activation after every hidden layer, linear output of width 1), `c` the input offset and
/// `s` the length scale (the normalisation keeps distances distances).
#[derive(Debug, Clone, PartialEq)]
pub struct MlpWeights {
    /// Input dimension.
    pub dim: usize,
    /// The layers, input first.
    pub layers: Vec<Dense>,
    /// Hidden activation.
    pub activation: Activation,
    /// Input offset `c` (length `dim`).
    pub offset: Vec<f64>,
    /// Length scale `s > 0`.
    pub scale: f64,
}

impl MlpWeights {
    /// Hidden widths.
    pub fn hidden(&self) -> Vec<usize> {
        self.layers
            .iter()
            .take(self.layers.len().saturating_sub(1))
            .map(|l| l.rows)
            .collect()
    }

    /// Checks shapes, widths, finiteness and the activation.
    pub fn validate(&self) -> Result<(), MlpError> {
        let bad = |m: String| Err(MlpError::InvalidModel(m));
        if self.layers.len() < 2 {
            return bad("at least one hidden layer is needed".into());
        }
        let mut width = self.dim;
        for (i, l) in self.layers.iter().enumerate() {
            if l.cols != width || l.weight.len() != l.rows * l.cols || l.bias.len() != l.rows {
                return bad(format!("layer {i} has inconsistent shapes"));
            }
            if l.rows == 0 || l.rows > MAX_WIDTH {
                return bad(format!("layer {i} has width {} (1..={MAX_WIDTH})", l.rows));
            }
            if l.weight.iter().chain(&l.bias).any(|v| !v.is_finite()) {
                return bad(format!("layer {i} has a non-finite parameter"));
            }
            width = l.rows;
        }
        if width != 1 {
            return bad(format!("the output layer must have width 1, has {width}"));
        }
        if self.offset.len() != self.dim || self.offset.iter().any(|v| !v.is_finite()) {
            return bad(format!("the offset must have {} finite entries", self.dim));
        }
        if !(self.scale.is_finite() && self.scale > 0.0) {
            return bad(format!(
                "scale must be finite and positive, got {}",
                self.scale
            ));
        }
        if let Activation::Softplus { beta } = self.activation
            && !(beta.is_finite() && beta > 0.0)
        {
            return bad(format!(
                "softplus beta must be finite and positive, got {beta}"
            ));
        }
        Ok(())
    }

    /// Seeded initial weights: uniform in `±1/√fan_in` (the usual default), zero biases except
    /// the output bias.
    pub fn initial(
        dim: usize,
        hidden: &[usize],
        activation: Activation,
        offset: Vec<f64>,
        scale: f64,
        seed: u64,
    ) -> Result<Self, MlpError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut sizes = vec![dim];
        sizes.extend_from_slice(hidden);
        sizes.push(1);
        let layers = sizes
            .windows(2)
            .map(|w| {
                let (cols, rows) = (w[0], w[1]);
                let bound = 1.0 / (cols as f64).sqrt();
                Dense {
                    rows,
                    cols,
                    weight: (0..rows * cols)
                        .map(|_| rng.random_range(-bound..bound))
                        .collect(),
                    bias: (0..rows).map(|_| rng.random_range(-bound..bound)).collect(),
                }
            })
            .collect();
        let w = Self {
            dim,
            layers,
            activation,
            offset,
            scale,
        };
        w.validate()?;
        Ok(w)
    }
}

/// A network SDF of dimension `D`, evaluated on the fast path.
///
/// Each layer's weights are also kept transposed (input-major), so the products run as
/// `z += W[:, i] · a_i` over contiguous columns: loops over the outputs without a reduction,
/// which the compiler vectorises.
#[derive(Debug, Clone, PartialEq)]
pub struct MlpSdf<const D: usize> {
    weights: MlpWeights,
    columns: Vec<Vec<f64>>,
}

impl<const D: usize> MlpSdf<D> {
    /// Wraps validated weights of input dimension `D`.
    pub fn new(weights: MlpWeights) -> Result<Self, MlpError> {
        weights.validate()?;
        if weights.dim != D {
            return Err(MlpError::InvalidModel(format!(
                "weights have input dimension {}, expected {D}",
                weights.dim
            )));
        }
        if D > 3 {
            return Err(MlpError::InvalidModel(format!(
                "the fast path evaluates dimensions up to 3, not {D}"
            )));
        }
        let columns = input_major(&weights);
        Ok(Self { weights, columns })
    }

    /// The weights.
    pub fn weights(&self) -> &MlpWeights {
        &self.weights
    }

    /// The arithmetic of one evaluation, counted from [`MlpSdf`]'s loops by the convention of
    /// [`fields::FlopCount`]: the input's normalisation (`2D`); per layer `2 · rows · cols`
    /// for each stream (the value, `D` tangents and, with the Hessian, its `D(D+1)/2`
    /// entries); per hidden unit the activation (softplus: 9 operations, `e^y` and
    /// `ln(1 + e)` by `fields::fast`; ReLU: none), the tangents' chain rule (`D`) and the Hessian's
    /// (4 per entry); at the end the value's scale and the Hessian's (`D(D+1)/2` divisions).
    pub fn flops(&self, hessian: bool) -> fields::FlopCount {
        let d = D as u64;
        let entries = if hessian { d * (d + 1) / 2 } else { 0 };
        let streams = 1 + d + entries;
        let layers = &self.weights.layers;
        let mut count = fields::FlopCount::arithmetic(2 * d + 1 + entries);
        for (l, layer) in layers.iter().enumerate() {
            let (r, c) = (layer.rows as u64, layer.cols as u64);
            count.arithmetic += streams * 2 * r * c;
            if l + 1 < layers.len() {
                let ops = match self.weights.activation {
                    Activation::Relu => 0,
                    Activation::Softplus { .. } => {
                        9 + fields::fast::EXP_FLOPS + fields::fast::LN_1P_FLOPS
                    }
                };
                count.arithmetic += r * (ops + d + 4 * entries);
            }
        }
        count
    }

    /// Value, gradient and (if `H`) Hessian by forward-mode propagation: the value, the `D`
    /// tangents and the Hessian's `D(D+1)/2` entries are streams through the same layers, and
    /// each layer's weights are loaded once for all of them ([`accumulate_streams`]).
    fn evaluate<const H: bool>(&self, x: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        if x.iter().all(|c| c.abs() <= INPUT_LIMIT) {
            return self.evaluate_at::<H>(Isa::current(), x);
        }
        // Beyond the limit the layers' sums overflow (∞ − ∞): the field is constant along the
        // clamped axes, the value the network has at the limit.
        let clamped = x.map(|c| c.clamp(-INPUT_LIMIT, INPUT_LIMIT));
        let (v, mut g, mut h) = self.evaluate_at::<H>(Isa::current(), &clamped);
        for k in 0..D {
            if clamped[k] != x[k] {
                g[k] = 0.0;
                for l in 0..D {
                    h[(k, l)] = 0.0;
                    h[(l, k)] = 0.0;
                }
            }
        }
        (v, g, h)
    }

    /// Value, gradient and Hessian (zero unless `H`) compiled for `isa` (or the portable
    /// level where this CPU lacks it): the same bits on every level (tested).
    pub fn evaluate_at<const H: bool>(
        &self,
        isa: Isa,
        x: &Vector<D>,
    ) -> (f64, Vector<D>, Matrix<D>) {
        fields::with_isa!(
            isa,
            self.evaluate_v4::<H>(x),
            self.evaluate_v3::<H>(x),
            self.evaluate_body::<H>(Isa::Portable, x)
        )
    }

    /// [`MlpSdf::evaluate_at`] compiled for [`Isa::X86V4`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]
    fn evaluate_v4<const H: bool>(&self, x: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        self.evaluate_body::<H>(Isa::X86V4, x)
    }

    /// [`MlpSdf::evaluate_at`] compiled for [`Isa::X86V3`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn evaluate_v3<const H: bool>(&self, x: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        self.evaluate_body::<H>(Isa::X86V3, x)
    }

    /// [`MlpSdf::evaluate_at`]'s body at one level.
    #[inline(always)]
    fn evaluate_body<const H: bool>(&self, isa: Isa, x: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        let w = &self.weights;
        let s = w.scale;
        let streams = 1 + D + if H { D * (D + 1) / 2 } else { 0 };
        // Stream 0: the value; 1 + k: ∂/∂u_k; hessian(k, l), k ≤ l: ∂²/∂u_k∂u_l.
        let hessian = |k: usize, l: usize| 1 + D + k * D - k * (k + 1) / 2 + l;
        let mut cur = [[0.0; MAX_WIDTH]; MAX_STREAMS];
        let mut next = [[0.0; MAX_WIDTH]; MAX_STREAMS];
        for k in 0..D {
            cur[0][k] = (x[k] - w.offset[k]) / s;
            cur[1 + k][k] = 1.0;
        }
        let last = w.layers.len() - 1;
        for (li, layer) in w.layers.iter().enumerate() {
            let rows = layer.rows;
            next[0][..rows].copy_from_slice(&layer.bias);
            for out in &mut next[1..streams] {
                out[..rows].fill(0.0);
            }
            accumulate_streams(
                isa,
                &self.columns[li],
                rows,
                layer.cols,
                streams,
                &cur,
                &mut next,
            );
            if li == last {
                std::mem::swap(&mut cur, &mut next);
                continue;
            }
            for j in 0..rows {
                let (v, d1, d2) = w.activation.eval(next[0][j]);
                cur[0][j] = v;
                for k in 0..D {
                    if H {
                        for l in k..D {
                            let e = hessian(k, l);
                            cur[e][j] = d2 * next[1 + k][j] * next[1 + l][j] + d1 * next[e][j];
                        }
                    }
                    cur[1 + k][j] = d1 * next[1 + k][j];
                }
            }
        }
        let value = s * cur[0][0];
        let gradient = Vector::<D>::from_fn(|k, _| cur[1 + k][0]);
        let mut out = Matrix::<D>::zeros();
        if H {
            for k in 0..D {
                for l in k..D {
                    out[(k, l)] = cur[hessian(k, l)][0] / s;
                    out[(l, k)] = cur[hessian(k, l)][0] / s;
                }
            }
        }
        (value, gradient, out)
    }
}

/// Each layer's weights transposed, input-major (`W[:, i]` contiguous).
pub(crate) fn input_major(weights: &MlpWeights) -> Vec<Vec<f64>> {
    weights
        .layers
        .iter()
        .map(|l| {
            let mut t = vec![0.0; l.rows * l.cols];
            for j in 0..l.rows {
                for i in 0..l.cols {
                    t[i * l.rows + j] = l.weight[j * l.cols + i];
                }
            }
            t
        })
        .collect()
}

/// The most streams one evaluation carries: `D ≤ 3` with the Hessian (1 + 3 + 6).
const MAX_STREAMS: usize = 10;

/// The stream counts [`accumulate_streams`] has kernels for, largest first.
pub(crate) const STREAM_GROUPS: [usize; 6] = [10, 6, 4, 3, 2, 1];

/// [`accumulate_streams`] for any number of streams (`inp.len()`), in groups of the sizes it
/// has kernels for: each stream's sums are those a single group would give.
pub(crate) fn accumulate_many(
    isa: Isa,
    columns: &[f64],
    rows: usize,
    cols: usize,
    inp: &[[f64; MAX_WIDTH]],
    out: &mut [[f64; MAX_WIDTH]],
) {
    let mut start = 0;
    while start < inp.len() {
        let left = inp.len() - start;
        let group = STREAM_GROUPS
            .into_iter()
            .find(|&g| g <= left)
            .expect("1 is a group");
        accumulate_streams(
            isa,
            columns,
            rows,
            cols,
            group,
            &inp[start..start + group],
            &mut out[start..start + group],
        );
        start += group;
    }
}

/// `out[s][..rows] += W · inp[s][..cols]` for the first `streams` streams, with input-major
/// `columns` (`W[:, i]` contiguous, `rows` long). Outputs go in blocks whose accumulators for
/// every stream stay in registers while the inputs stream past: each weight is loaded once and
/// serves all streams (one load per `streams` multiply-adds instead of one per multiply-add),
/// each output's sum runs over the inputs in order, as a single stream would. At
/// instruction-set level `isa`, never inlined (as `ncds`'s layer kernel).
#[inline(never)]
pub(crate) fn accumulate_streams(
    isa: Isa,
    columns: &[f64],
    rows: usize,
    cols: usize,
    streams: usize,
    inp: &[[f64; MAX_WIDTH]],
    out: &mut [[f64; MAX_WIDTH]],
) {
    fields::with_isa!(
        isa,
        accumulate_streams_v4(columns, rows, cols, streams, inp, out),
        accumulate_streams_v3(columns, rows, cols, streams, inp, out),
        accumulate_streams_body::<1>(columns, rows, cols, streams, inp, out)
    )
}

/// [`accumulate_streams`] compiled for [`Isa::X86V4`]: blocks twice as wide, so that as many
/// registers accumulate as at x86-64-v3 with vectors of eight doubles.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]
fn accumulate_streams_v4(
    columns: &[f64],
    rows: usize,
    cols: usize,
    streams: usize,
    inp: &[[f64; MAX_WIDTH]],
    out: &mut [[f64; MAX_WIDTH]],
) {
    accumulate_streams_body::<2>(columns, rows, cols, streams, inp, out)
}

/// [`accumulate_streams`] compiled for [`Isa::X86V3`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn accumulate_streams_v3(
    columns: &[f64],
    rows: usize,
    cols: usize,
    streams: usize,
    inp: &[[f64; MAX_WIDTH]],
    out: &mut [[f64; MAX_WIDTH]],
) {
    accumulate_streams_body::<1>(columns, rows, cols, streams, inp, out)
}

/// [`accumulate_streams`]'s loops, with output blocks `WIDE` times the x86-64-v3 width (each
/// output's sum runs over the inputs in order whatever the block, so the bits do not change).
#[inline(always)]
fn accumulate_streams_body<const WIDE: usize>(
    columns: &[f64],
    rows: usize,
    cols: usize,
    streams: usize,
    inp: &[[f64; MAX_WIDTH]],
    out: &mut [[f64; MAX_WIDTH]],
) {
    match (streams, WIDE) {
        (1, 1) => blocks::<1, 16>(columns, rows, cols, inp, out),
        (2, 1) => blocks::<2, 16>(columns, rows, cols, inp, out),
        (3, 1) => blocks::<3, 8>(columns, rows, cols, inp, out),
        (4, 1) => blocks::<4, 8>(columns, rows, cols, inp, out),
        (6, 1) => blocks::<6, 8>(columns, rows, cols, inp, out),
        (10, 1) => blocks::<10, 4>(columns, rows, cols, inp, out),
        (1, _) => blocks::<1, 32>(columns, rows, cols, inp, out),
        (2, _) => blocks::<2, 32>(columns, rows, cols, inp, out),
        (3, _) => blocks::<3, 16>(columns, rows, cols, inp, out),
        (4, _) => blocks::<4, 16>(columns, rows, cols, inp, out),
        (6, _) => blocks::<6, 16>(columns, rows, cols, inp, out),
        (10, _) => blocks::<10, 8>(columns, rows, cols, inp, out),
        (n, _) => unreachable!("{n} streams: callers pass 1, 2, 3, 4, 6 or 10 ({STREAM_GROUPS:?})"),
    }
}

#[inline(always)]
fn blocks<const S: usize, const B: usize>(
    columns: &[f64],
    rows: usize,
    cols: usize,
    inp: &[[f64; MAX_WIDTH]],
    out: &mut [[f64; MAX_WIDTH]],
) {
    let mut j = 0;
    while j + B <= rows {
        block::<S, B>(columns, rows, cols, j, inp, out);
        j += B;
    }
    while j < rows {
        block::<S, 1>(columns, rows, cols, j, inp, out);
        j += 1;
    }
}

#[inline(always)]
fn block<const S: usize, const B: usize>(
    columns: &[f64],
    rows: usize,
    cols: usize,
    j: usize,
    inp: &[[f64; MAX_WIDTH]],
    out: &mut [[f64; MAX_WIDTH]],
) {
    let mut acc = [[0.0; B]; S];
    for (a, o) in acc.iter_mut().zip(out.iter()) {
        a.copy_from_slice(&o[j..j + B]);
    }
    for i in 0..cols {
        let col: &[f64; B] = columns[i * rows + j..i * rows + j + B]
            .try_into()
            .expect("block inside the column");
        for (a, x) in acc.iter_mut().zip(inp.iter()) {
            let xi = x[i];
            for m in 0..B {
                a[m] = col[m].mul_add(xi, a[m]);
            }
        }
    }
    for (a, o) in acc.iter().zip(out.iter_mut()) {
        o[j..j + B].copy_from_slice(a);
    }
}

/// The largest input coordinate the network is evaluated at (physical units); farther points
/// are clamped to it, so that every finite point has a finite answer. No point a robot or a
/// LASA skill reaches comes near it.
pub const INPUT_LIMIT: f64 = 1e100;

impl<const D: usize> DistanceField<D> for MlpSdf<D> {
    fn distance_and_gradient(&self, p: &Vector<D>) -> (f64, Vector<D>) {
        let (v, g, _) = self.evaluate::<false>(p);
        (v, g)
    }
}

impl<const D: usize> DistanceFieldHessian<D> for MlpSdf<D> {
    fn distance_gradient_hessian(&self, p: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        self.evaluate::<true>(p)
    }
}
