//! A network of any input dimension differentiated along some of its inputs only, on the same
//! allocation-free forward-mode path as [`crate::MlpSdf`]: a field that is a distance in some
//! inputs and a parameter in the others (the configuration-space distance field: a distance in
//! the joints, asked about a point).

use fields::Vector;
use fields::simd::Isa;

use crate::error::MlpError;
use crate::model::{INPUT_LIMIT, MAX_WIDTH, MlpWeights, accumulate_many, input_major};

/// The most inputs [`MlpAlong`] differentiates along (the Panda's seven joints).
pub const MAX_ALONG: usize = 7;

/// Streams of one evaluation with the Hessian along [`MAX_ALONG`] inputs: the value, the
/// tangents and the Hessian's upper triangle.
const MAX_STREAMS: usize = 1 + MAX_ALONG + MAX_ALONG * (MAX_ALONG + 1) / 2;

/// Points evaluated together by [`MlpAlong::values`] (each a stream, sharing the weights'
/// loads).
const VALUE_GROUP: usize = 10;

/// Value, gradient and Hessian along the chosen inputs (the first `along.len()` entries and
/// rows are used, in the order the inputs were given).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlongJet {
    /// The network's value (`scale · N(u)`).
    pub value: f64,
    /// `∂/∂x_{along[k]}`.
    pub grad: [f64; MAX_ALONG],
    /// `∂²/∂x_{along[k]}∂x_{along[l]}`.
    pub hess: [[f64; MAX_ALONG]; MAX_ALONG],
}

/// A network of input dimension `D` (see [`MlpWeights`]), evaluated with its derivatives
/// along the inputs `along`.
#[derive(Debug, Clone, PartialEq)]
pub struct MlpAlong<const D: usize> {
    weights: MlpWeights,
    columns: Vec<Vec<f64>>,
    along: Vec<usize>,
}

impl<const D: usize> MlpAlong<D> {
    /// Wraps validated weights of input dimension `D`, differentiated along the distinct inputs
    /// `along` (at most [`MAX_ALONG`], each below `D`).
    pub fn new(weights: MlpWeights, along: &[usize]) -> Result<Self, MlpError> {
        weights.validate()?;
        if weights.dim != D {
            return Err(MlpError::InvalidModel(format!(
                "weights have input dimension {}, expected {D}",
                weights.dim
            )));
        }
        let distinct = along
            .iter()
            .enumerate()
            .all(|(i, &k)| k < D && !along[..i].contains(&k));
        if along.is_empty() || along.len() > MAX_ALONG || !distinct {
            return Err(MlpError::InvalidModel(format!(
                "the derivative inputs {along:?} must be distinct, 1 to {MAX_ALONG} of them, each below {D}"
            )));
        }
        Ok(Self {
            columns: input_major(&weights),
            weights,
            along: along.to_vec(),
        })
    }

    /// The weights.
    pub fn weights(&self) -> &MlpWeights {
        &self.weights
    }

    /// The inputs it is differentiated along.
    pub fn along(&self) -> &[usize] {
        &self.along
    }

    /// Value, gradient and (if `hessian`) Hessian along the chosen inputs at `x`. Coordinates
    /// beyond ±[`INPUT_LIMIT`] are clamped to it, with zero derivatives along them.
    pub fn jet(&self, x: &Vector<D>, hessian: bool) -> AlongJet {
        let clamped = x.map(|c| c.clamp(-INPUT_LIMIT, INPUT_LIMIT));
        let mut jet = if hessian {
            self.evaluate::<true>(&clamped)
        } else {
            self.evaluate::<false>(&clamped)
        };
        for (k, &i) in self.along.iter().enumerate() {
            if clamped[i] != x[i] {
                jet.grad[k] = 0.0;
                for l in 0..MAX_ALONG {
                    jet.hess[k][l] = 0.0;
                    jet.hess[l][k] = 0.0;
                }
            }
        }
        jet
    }

    fn evaluate<const H: bool>(&self, x: &Vector<D>) -> AlongJet {
        let isa = Isa::current();
        let w = &self.weights;
        let s = w.scale;
        let t = self.along.len();
        let streams = 1 + t + if H { t * (t + 1) / 2 } else { 0 };
        // Stream 0: the value; 1 + k: ∂/∂u_{along[k]}; hessian(k, l), k ≤ l.
        let hessian = |k: usize, l: usize| 1 + t + k * t - k * (k + 1) / 2 + l;
        let mut cur = [[0.0; MAX_WIDTH]; MAX_STREAMS];
        let mut next = [[0.0; MAX_WIDTH]; MAX_STREAMS];
        for i in 0..D {
            cur[0][i] = (x[i] - w.offset[i]) / s;
        }
        for (k, &i) in self.along.iter().enumerate() {
            cur[1 + k][i] = 1.0;
        }
        let last = w.layers.len() - 1;
        for (li, layer) in w.layers.iter().enumerate() {
            let rows = layer.rows;
            next[0][..rows].copy_from_slice(&layer.bias);
            for out in &mut next[1..streams] {
                out[..rows].fill(0.0);
            }
            accumulate_many(
                isa,
                &self.columns[li],
                rows,
                layer.cols,
                &cur[..streams],
                &mut next[..streams],
            );
            if li == last {
                std::mem::swap(&mut cur, &mut next);
                continue;
            }
            for j in 0..rows {
                let (v, d1, d2) = w.activation.eval(next[0][j]);
                cur[0][j] = v;
                for k in 0..t {
                    if H {
                        for l in k..t {
                            let e = hessian(k, l);
                            cur[e][j] = d2 * next[1 + k][j] * next[1 + l][j] + d1 * next[e][j];
                        }
                    }
                    cur[1 + k][j] = d1 * next[1 + k][j];
                }
            }
        }
        let mut jet = AlongJet {
            value: s * cur[0][0],
            grad: [0.0; MAX_ALONG],
            hess: [[0.0; MAX_ALONG]; MAX_ALONG],
        };
        for k in 0..t {
            jet.grad[k] = cur[1 + k][0];
            if H {
                for l in k..t {
                    jet.hess[k][l] = cur[hessian(k, l)][0] / s;
                    jet.hess[l][k] = jet.hess[k][l];
                }
            }
        }
        jet
    }

    /// The values alone at many points (`out[i]` at `xs[i]`; `out` as long as `xs`), a group of
    /// points at a time through each layer, so that each weight is loaded once per group.
    /// Coordinates are clamped to ±[`INPUT_LIMIT`]. Each value is the bits [`MlpAlong::jet`]
    /// gives.
    pub fn values(&self, xs: &[Vector<D>], out: &mut [f64]) {
        assert_eq!(xs.len(), out.len(), "one output per point");
        let isa = Isa::current();
        let w = &self.weights;
        let s = w.scale;
        let last = w.layers.len() - 1;
        let mut cur = [[0.0; MAX_WIDTH]; VALUE_GROUP];
        let mut next = [[0.0; MAX_WIDTH]; VALUE_GROUP];
        for (group, values) in xs.chunks(VALUE_GROUP).zip(out.chunks_mut(VALUE_GROUP)) {
            let n = group.len();
            for (row, x) in cur.iter_mut().zip(group) {
                for i in 0..D {
                    row[i] = (x[i].clamp(-INPUT_LIMIT, INPUT_LIMIT) - w.offset[i]) / s;
                }
            }
            for (li, layer) in w.layers.iter().enumerate() {
                let rows = layer.rows;
                for row in &mut next[..n] {
                    row[..rows].copy_from_slice(&layer.bias);
                }
                accumulate_many(
                    isa,
                    &self.columns[li],
                    rows,
                    layer.cols,
                    &cur[..n],
                    &mut next[..n],
                );
                if li == last {
                    break;
                }
                for (c, z) in cur[..n].iter_mut().zip(&next[..n]) {
                    for j in 0..rows {
                        c[j] = w.activation.eval(z[j]).0;
                    }
                }
            }
            for (v, z) in values.iter_mut().zip(&next[..n]) {
                *v = s * z[0];
            }
        }
    }
}
