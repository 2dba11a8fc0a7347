//! The network's weights and the fast inference path: value, gradient and Hessian by
//! forward-mode propagation on the stack (no allocation, no training graph).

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
    #[inline]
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
                // One exponential serves all three: e = exp(−|βz|).
                let y = beta * z;
                let e = (-y.abs()).exp();
                let s = y.max(0.0) + e.ln_1p();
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
        let columns = weights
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
            .collect();
        Ok(Self { weights, columns })
    }

    /// The weights.
    pub fn weights(&self) -> &MlpWeights {
        &self.weights
    }

    /// The arithmetic of one evaluation, counted from [`MlpSdf`]'s loops by the convention of
    /// [`fields::FlopCount`]: the input's normalisation (`2D`); per layer `2 · rows · cols`
    /// for each stream (the value, `D` tangents and, with the Hessian, its `D(D+1)/2`
    /// entries); per hidden unit the activation (softplus: 9 operations and two library calls,
    /// `exp` and `ln_1p`; ReLU: none), the tangents' chain rule (`D`) and the Hessian's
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
                let (ops, calls) = match self.weights.activation {
                    Activation::Relu => (0, 0),
                    Activation::Softplus { .. } => (9, 2),
                };
                count.arithmetic += r * (ops + d + 4 * entries);
                count.library_calls += r * calls;
            }
        }
        count
    }

    /// Value, gradient and (if `H`) Hessian by forward-mode propagation.
    fn evaluate<const H: bool>(&self, x: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        let w = &self.weights;
        let s = w.scale;
        // Streams: value `a`, tangents `t[k]` = ∂a/∂u_k, second derivatives `h[k][l]` (k ≤ l).
        let mut a = [0.0; MAX_WIDTH];
        let mut t = [[0.0; MAX_WIDTH]; D];
        let mut h = [[[0.0; MAX_WIDTH]; D]; D];
        for k in 0..D {
            a[k] = (x[k] - w.offset[k]) / s;
            t[k][k] = 1.0;
        }
        let mut z = [0.0; MAX_WIDTH];
        let mut tz = [[0.0; MAX_WIDTH]; D];
        let mut hz = [[[0.0; MAX_WIDTH]; D]; D];
        let last = w.layers.len() - 1;
        for (li, layer) in w.layers.iter().enumerate() {
            let rows = layer.rows;
            let columns = &self.columns[li];
            z[..rows].copy_from_slice(&layer.bias);
            for (k, (tk, hk)) in tz.iter_mut().zip(hz.iter_mut()).enumerate() {
                tk[..rows].fill(0.0);
                if H {
                    for hkl in &mut hk[k..] {
                        hkl[..rows].fill(0.0);
                    }
                }
            }
            let cols = layer.cols;
            accumulate(columns, rows, &a[..cols], &mut z[..rows]);
            for k in 0..D {
                accumulate(columns, rows, &t[k][..cols], &mut tz[k][..rows]);
                if H {
                    for l in k..D {
                        accumulate(columns, rows, &h[k][l][..cols], &mut hz[k][l][..rows]);
                    }
                }
            }
            if li == last {
                a[..rows].copy_from_slice(&z[..rows]);
                for k in 0..D {
                    t[k][..rows].copy_from_slice(&tz[k][..rows]);
                    if H {
                        for l in k..D {
                            h[k][l][..rows].copy_from_slice(&hz[k][l][..rows]);
                        }
                    }
                }
                continue;
            }
            for j in 0..rows {
                let (v, d1, d2) = w.activation.eval(z[j]);
                a[j] = v;
                for k in 0..D {
                    if H {
                        for l in k..D {
                            h[k][l][j] = d2 * tz[k][j] * tz[l][j] + d1 * hz[k][l][j];
                        }
                    }
                    t[k][j] = d1 * tz[k][j];
                }
            }
        }
        let value = s * a[0];
        let gradient = Vector::<D>::from_fn(|k, _| t[k][0]);
        let mut hessian = Matrix::<D>::zeros();
        if H {
            for k in 0..D {
                for l in k..D {
                    hessian[(k, l)] = h[k][l][0] / s;
                    hessian[(l, k)] = h[k][l][0] / s;
                }
            }
        }
        (value, gradient, hessian)
    }
}

/// `out += W x` for input-major `columns` (`W[:, i]` contiguous, `rows` long).
///
/// Outputs are taken in blocks that stay in registers while the inputs stream past: 32 at a time
/// (eight independent vector accumulators, enough to hide the FMA latency), then 8, then one.
#[inline]
fn accumulate(columns: &[f64], rows: usize, x: &[f64], out: &mut [f64]) {
    let mut j = 0;
    while j + 32 <= rows {
        block::<32>(columns, rows, x, j, out);
        j += 32;
    }
    while j + 8 <= rows {
        block::<8>(columns, rows, x, j, out);
        j += 8;
    }
    while j < rows {
        block::<1>(columns, rows, x, j, out);
        j += 1;
    }
}

#[inline(always)]
fn block<const B: usize>(columns: &[f64], rows: usize, x: &[f64], j: usize, out: &mut [f64]) {
    let mut acc = [0.0; B];
    acc.copy_from_slice(&out[j..j + B]);
    for (i, &xi) in x.iter().enumerate() {
        let col: &[f64; B] = columns[i * rows + j..i * rows + j + B]
            .try_into()
            .expect("block inside the column");
        for m in 0..B {
            acc[m] = col[m].mul_add(xi, acc[m]);
        }
    }
    out[j..j + B].copy_from_slice(&acc);
}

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
