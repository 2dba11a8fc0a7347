//! The NCDS model: plain weights, and the hand-written inference path with its exact Jacobian.

use std::num::NonZeroUsize;

use fields::simd::Isa;
use fields::{ContractiveSystem, FieldError, Matrix, Vector, VectorField};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::NcdsError;
use crate::fast;
use crate::quadrature::gauss_legendre_unit;

/// Widest layer the allocation-free inference path supports.
pub const MAX_WIDTH: usize = 256;
/// Most quadrature nodes the allocation-free inference path supports.
pub const MAX_NODES: usize = 16;
/// Quadrature nodes evaluated together by the inference path.
pub const LANES: usize = 8;

/// How states and time are normalised for the network: `q = (x − goal) / scale` and
/// `s = t / time_scale`; for the NCDS one unit of normalised time is one (mean) demonstration
/// step.
pub use fields::Normalisation;

/// A dense layer `y = W x + b`, `W` row-major with `rows × cols` entries.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    /// Output size.
    pub rows: usize,
    /// Input size.
    pub cols: usize,
    /// Row-major weights.
    pub weight: Vec<f64>,
    /// Biases (`rows`).
    pub bias: Vec<f64>,
}

/// Everything that defines a trained NCDS: the Jacobian network `G_θ` (hidden layers with
/// `tanh`, a linear output of size `D²` read row-major as `G`), the raw `ε` parameters, the
/// quadrature and the normalisation.
#[derive(Debug, Clone, PartialEq)]
pub struct NcdsWeights {
    /// State dimension `D`.
    pub dim: usize,
    /// The layers, input to output.
    pub layers: Vec<Layer>,
    /// Raw `ε` parameters: `ε_i = eps_floor + softplus(eps_raw_i)`, so `ε_i > 0` always.
    pub eps_raw: Vec<f64>,
    /// Lower bound of every `ε_i` (in normalised units).
    pub eps_floor: f64,
    /// Gauss–Legendre nodes of the line integral.
    pub quadrature_nodes: usize,
    /// State and time normalisation.
    pub normalisation: Normalisation,
}

/// `ln(1 + eˣ)`, stable for any `x`.
pub(crate) fn softplus(x: f64) -> f64 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

impl NcdsWeights {
    /// A freshly initialised network: Glorot-uniform weights (the output layer scaled by 0.1,
    /// so that `G` starts small), zero biases, `ε_i = eps_floor + softplus(−4)`. Seeded.
    pub fn initial(
        dim: usize,
        hidden: &[usize],
        quadrature_nodes: usize,
        eps_floor: f64,
        normalisation: Normalisation,
        seed: u64,
    ) -> Result<Self, NcdsError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut sizes = vec![dim];
        sizes.extend_from_slice(hidden);
        sizes.push(dim * dim);
        let n_layers = sizes.len() - 1;
        let layers = (0..n_layers)
            .map(|l| {
                let (cols, rows) = (sizes[l], sizes[l + 1]);
                let bound =
                    (6.0 / (rows + cols) as f64).sqrt() * if l + 1 == n_layers { 0.1 } else { 1.0 };
                Layer {
                    rows,
                    cols,
                    weight: (0..rows * cols)
                        .map(|_| rng.random_range(-bound..=bound))
                        .collect(),
                    bias: vec![0.0; rows],
                }
            })
            .collect();
        let w = Self {
            dim,
            layers,
            eps_raw: vec![-8.0; dim],
            eps_floor,
            quadrature_nodes,
            normalisation,
        };
        w.validate()?;
        Ok(w)
    }

    /// Checks shapes, sizes and finiteness.
    pub fn validate(&self) -> Result<(), NcdsError> {
        let bad = |m: String| Err(NcdsError::InvalidModel(m));
        if self.dim == 0 {
            return bad("dimension 0".into());
        }
        if self.layers.len() < 2 {
            return bad("the network needs at least one hidden layer".into());
        }
        let mut width = self.dim;
        for (i, l) in self.layers.iter().enumerate() {
            if l.cols != width {
                return bad(format!(
                    "layer {i} takes {} inputs, the previous layer gives {width}",
                    l.cols
                ));
            }
            if l.weight.len() != l.rows * l.cols || l.bias.len() != l.rows {
                return bad(format!(
                    "layer {i}: weight or bias has the wrong number of entries"
                ));
            }
            if l.rows == 0 || l.rows > MAX_WIDTH {
                return bad(format!(
                    "layer {i} has width {}, allowed 1..={MAX_WIDTH}",
                    l.rows
                ));
            }
            if l.weight.iter().chain(&l.bias).any(|v| !v.is_finite()) {
                return bad(format!("layer {i} has non-finite parameters"));
            }
            width = l.rows;
        }
        if width != self.dim * self.dim {
            return bad(format!(
                "the output layer has {width} outputs, expected D² = {}",
                self.dim * self.dim
            ));
        }
        if self.eps_raw.len() != self.dim || self.eps_raw.iter().any(|v| !v.is_finite()) {
            return bad("eps_raw must have D finite entries".into());
        }
        if !(self.eps_floor.is_finite() && self.eps_floor > 0.0) {
            return bad(format!(
                "eps_floor must be positive, got {}",
                self.eps_floor
            ));
        }
        if self.quadrature_nodes == 0 || self.quadrature_nodes > MAX_NODES {
            return bad(format!("quadrature_nodes must be in 1..={MAX_NODES}"));
        }
        let n = &self.normalisation;
        if n.goal.len() != self.dim || n.goal.iter().any(|v| !v.is_finite()) {
            return bad("the goal must have D finite entries".into());
        }
        if !(n.scale.is_finite() && n.scale > 0.0 && n.time_scale.is_finite() && n.time_scale > 0.0)
        {
            return bad("scale and time_scale must be positive".into());
        }
        Ok(())
    }

    /// `ε_i = eps_floor + softplus(eps_raw_i)`.
    pub fn eps(&self) -> Vec<f64> {
        self.eps_raw
            .iter()
            .map(|&r| self.eps_floor + softplus(r))
            .collect()
    }

    /// Hidden layer widths.
    pub fn hidden(&self) -> Vec<usize> {
        self.layers[..self.layers.len() - 1]
            .iter()
            .map(|l| l.rows)
            .collect()
    }
}

/// A trained NCDS ready for control: `f(x)` in physical units (state units per second).
#[derive(Debug, Clone)]
pub struct Ncds<const D: usize> {
    weights: NcdsWeights,
    eps: Vector<D>,
    /// Nodes and weights in blocks of [`LANES`], padded with weight 0.
    lane_nodes: Vec<[f64; LANES]>,
    lane_weights: Vec<[f64; LANES]>,
    goal: Vector<D>,
}

/// Dot product with four accumulators (vectorises).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// Rows of a layer computed together: 4 rows × [`LANES`] nodes give eight independent
/// four-wide accumulator chains at x86-64-v3, enough to hide the latency of the additions.
/// At x86-64-v4 they are four eight-wide chains; 2, 6 and 8 rows measured slower there.
const ROWS: usize = 4;

/// What [`dense_block`] does with `Σ_c W[i][c] · input[c·LANES + lane]`.
#[derive(Clone, Copy)]
enum Post<'a> {
    /// `tanh(W x + b)`: a hidden layer.
    Tanh,
    /// `W x + b`: the output layer.
    Affine,
    /// `(1 − y²) ⊙ W ẋ`: the tangent of a hidden layer whose output is `y` (same layout).
    TanhTangent(&'a [f64]),
    /// `W ẋ`: the tangent of the output layer.
    Linear,
}

/// `output[i·LANES + lane] = post(Σ_c W[i][c] · input[c·LANES + lane])` for one block, at
/// instruction-set level `isa`. Never inlined: inlined into the velocity, its accumulators
/// spill and `tanh` stops vectorising (measured: 33 µs per velocity instead of 9).
#[inline(never)]
fn dense_block(isa: Isa, layer: &Layer, input: &[f64], output: &mut [f64], post: Post<'_>) {
    fields::with_isa!(
        isa,
        dense_block_v4(layer, input, output, post),
        dense_block_v3(layer, input, output, post),
        dense_block_body(layer, input, output, post)
    )
}

/// [`dense_block`] compiled for [`Isa::X86V3`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn dense_block_v3(layer: &Layer, input: &[f64], output: &mut [f64], post: Post<'_>) {
    dense_block_body(layer, input, output, post)
}

/// [`dense_block`] compiled for [`Isa::X86V4`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]
fn dense_block_v4(layer: &Layer, input: &[f64], output: &mut [f64], post: Post<'_>) {
    dense_block_body(layer, input, output, post)
}

/// The first hidden layer of one block, `output[i·LANES + lane] = tanh(t[lane] · wq[i] + b[i])`
/// with `wq = W₀ q`, at level `isa`: a function of its own, because written inline in the
/// velocity its `tanh` did not vectorise in the target-feature copy (measured: 13.3 µs per
/// velocity against 8.8 µs with the workspace built for x86-64-v3).
#[inline(never)]
fn first_layer(isa: Isa, t: &[f64; LANES], wq: &[f64], bias: &[f64], output: &mut [f64]) {
    fields::with_isa!(
        isa,
        first_layer_v4(t, wq, bias, output),
        first_layer_v3(t, wq, bias, output),
        first_layer_body(t, wq, bias, output)
    )
}

/// [`first_layer`] compiled for [`Isa::X86V4`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]
fn first_layer_v4(t: &[f64; LANES], wq: &[f64], bias: &[f64], output: &mut [f64]) {
    first_layer_body(t, wq, bias, output)
}

/// [`first_layer`] compiled for [`Isa::X86V3`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn first_layer_v3(t: &[f64; LANES], wq: &[f64], bias: &[f64], output: &mut [f64]) {
    first_layer_body(t, wq, bias, output)
}

/// [`first_layer`]'s loop.
#[inline(always)]
fn first_layer_body(t: &[f64; LANES], wq: &[f64], bias: &[f64], output: &mut [f64]) {
    for ((out, &w), &b) in output.chunks_exact_mut(LANES).zip(wq).zip(bias) {
        for lane in 0..LANES {
            out[lane] = fast::tanh(t[lane] * w + b);
        }
    }
}

/// [`dense_block`]'s loops.
#[inline(always)]
fn dense_block_body(layer: &Layer, input: &[f64], output: &mut [f64], post: Post<'_>) {
    let cols = layer.cols;
    let biased = matches!(post, Post::Tanh | Post::Affine);
    let mut i = 0;
    while i < layer.rows {
        let n = ROWS.min(layer.rows - i);
        let mut acc = [[0.0; LANES]; ROWS];
        if biased {
            for (r, a) in acc.iter_mut().enumerate().take(n) {
                *a = [layer.bias[i + r]; LANES];
            }
        }
        if n == ROWS {
            let rows: [&[f64]; ROWS] =
                std::array::from_fn(|r| &layer.weight[(i + r) * cols..(i + r + 1) * cols]);
            for c in 0..cols {
                let x = &input[c * LANES..(c + 1) * LANES];
                for r in 0..ROWS {
                    let w = rows[r][c];
                    for lane in 0..LANES {
                        acc[r][lane] += w * x[lane];
                    }
                }
            }
        } else {
            for (r, a) in acc.iter_mut().enumerate().take(n) {
                let row = &layer.weight[(i + r) * cols..(i + r + 1) * cols];
                for (c, &w) in row.iter().enumerate() {
                    let x = &input[c * LANES..(c + 1) * LANES];
                    for lane in 0..LANES {
                        a[lane] += w * x[lane];
                    }
                }
            }
        }
        for (r, a) in acc.iter().enumerate().take(n) {
            let at = (i + r) * LANES;
            let out = &mut output[at..at + LANES];
            match post {
                Post::Tanh => {
                    for lane in 0..LANES {
                        out[lane] = fast::tanh(a[lane]);
                    }
                }
                Post::Affine | Post::Linear => out.copy_from_slice(a),
                Post::TanhTangent(y) => {
                    let y = &y[at..at + LANES];
                    for lane in 0..LANES {
                        out[lane] = (1.0 - y[lane] * y[lane]) * a[lane];
                    }
                }
            }
        }
        i += n;
    }
}

impl<const D: usize> Ncds<D> {
    /// Builds the inference model; `weights.dim` must be `D`.
    pub fn new(weights: &NcdsWeights) -> Result<Self, NcdsError> {
        weights.validate()?;
        if weights.dim != D {
            return Err(NcdsError::InvalidModel(format!(
                "the weights are for D = {}, the model is D = {D}",
                weights.dim
            )));
        }
        let n = NonZeroUsize::new(weights.quadrature_nodes)
            .ok_or_else(|| NcdsError::InvalidModel("no quadrature nodes".into()))?;
        let (nodes, node_weights) = gauss_legendre_unit(n);
        let blocks = nodes.len().div_ceil(LANES);
        let mut lane_nodes = vec![[0.0; LANES]; blocks];
        let mut lane_weights = vec![[0.0; LANES]; blocks];
        for (k, (&t, &w)) in nodes.iter().zip(&node_weights).enumerate() {
            lane_nodes[k / LANES][k % LANES] = t;
            lane_weights[k / LANES][k % LANES] = w;
        }
        Ok(Self {
            lane_nodes,
            lane_weights,
            eps: Vector::<D>::from_vec(weights.eps()),
            goal: Vector::<D>::from_column_slice(&weights.normalisation.goal),
            weights: weights.clone(),
        })
    }

    /// The weights the model was built from.
    pub fn weights(&self) -> &NcdsWeights {
        &self.weights
    }

    /// `ε` (normalised units).
    pub fn eps(&self) -> &Vector<D> {
        &self.eps
    }

    /// Physical state to normalised state.
    pub fn normalise(&self, x: &Vector<D>) -> Vector<D> {
        (x - self.goal) / self.weights.normalisation.scale
    }

    /// Normalised state to physical state.
    pub fn denormalise(&self, q: &Vector<D>) -> Vector<D> {
        self.goal + q * self.weights.normalisation.scale
    }

    /// The network output `G(c)` (row-major `D × D`) at one normalised point.
    pub fn jacobian_network(&self, c: &Vector<D>) -> Matrix<D> {
        let layers = &self.weights.layers;
        let mut act: Vec<f64> = c.as_slice().to_vec();
        for (l, layer) in layers.iter().enumerate() {
            act = (0..layer.rows)
                .map(|i| {
                    let v = dot(&layer.weight[i * layer.cols..(i + 1) * layer.cols], &act)
                        + layer.bias[i];
                    if l + 1 == layers.len() { v } else { v.tanh() }
                })
                .collect();
        }
        Matrix::<D>::from_row_slice(&act)
    }

    /// The velocity in normalised units, `f(q) = Σ_k w_k Ĵ(t_k q) q` with
    /// `Ĵ = −(GᵀG + diag ε)`. Allocation-free. The nodes go through the network in blocks of
    /// [`LANES`], stored feature-major (`act[feature · LANES + lane]`), so every weight is
    /// loaded once per block and the inner loops vectorise.
    pub fn velocity_normalised(&self, q: &Vector<D>) -> Vector<D> {
        self.velocity_normalised_at(Isa::current(), q)
    }

    /// [`Ncds::velocity_normalised`] compiled for `isa` (or the portable level where this
    /// CPU lacks it): the same bits on every level (tested).
    pub fn velocity_normalised_at(&self, isa: Isa, q: &Vector<D>) -> Vector<D> {
        fields::with_isa!(
            isa,
            self.velocity_v4(q),
            self.velocity_v3(q),
            self.velocity_body(Isa::Portable, q)
        )
    }

    /// [`Ncds::velocity_normalised`] compiled for [`Isa::X86V4`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]
    fn velocity_v4(&self, q: &Vector<D>) -> Vector<D> {
        self.velocity_body(Isa::X86V4, q)
    }

    /// [`Ncds::velocity_normalised`] compiled for [`Isa::X86V3`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn velocity_v3(&self, q: &Vector<D>) -> Vector<D> {
        self.velocity_body(Isa::X86V3, q)
    }

    /// [`Ncds::velocity_normalised`]'s body at one level.
    #[inline(always)]
    fn velocity_body(&self, isa: Isa, q: &Vector<D>) -> Vector<D> {
        let layers = &self.weights.layers;
        let last = layers.len() - 1;
        let mut s = Vector::<D>::zeros();
        let mut buf_a = [0.0; MAX_WIDTH * LANES];
        let mut buf_b = [0.0; MAX_WIDTH * LANES];
        // First layer: W₀(t q) = t (W₀ q), so one product serves every node of every block.
        let first = &layers[0];
        let mut wq = [0.0; MAX_WIDTH];
        for (i, v) in wq.iter_mut().enumerate().take(first.rows) {
            *v = dot(&first.weight[i * D..(i + 1) * D], q.as_slice());
        }
        for (t_block, w_block) in self.lane_nodes.iter().zip(&self.lane_weights) {
            first_layer(
                isa,
                t_block,
                &wq[..first.rows],
                &first.bias,
                &mut buf_a[..first.rows * LANES],
            );
            let (mut input, mut output) = (&mut buf_a, &mut buf_b);
            for (l, layer) in layers.iter().enumerate().skip(1) {
                dense_block(
                    isa,
                    layer,
                    &input[..layer.cols * LANES],
                    &mut output[..layer.rows * LANES],
                    if l == last { Post::Affine } else { Post::Tanh },
                );
                std::mem::swap(&mut input, &mut output);
            }
            // input[(r·D + c)·LANES + lane] = G_lane[r][c]; accumulate w·Gᵀ(G q).
            for lane in 0..LANES {
                let w = w_block[lane];
                if w == 0.0 {
                    continue;
                }
                let g = |r: usize, c: usize| input[(r * D + c) * LANES + lane];
                let mut u = [0.0; D];
                for (r, ur) in u.iter_mut().enumerate() {
                    *ur = (0..D).map(|c| g(r, c) * q[c]).sum();
                }
                for c in 0..D {
                    s[c] += w * (0..D).map(|r| g(r, c) * u[r]).sum::<f64>();
                }
            }
        }
        -(s + self.eps.component_mul(q))
    }

    /// The arithmetic of one [`Ncds::velocity_normalised`], counted from its loops
    /// ([`fields::FlopCount`]'s convention; `tanh` as [`crate::TANH_FLOPS`]). Per block of
    /// [`LANES`] nodes (padding lanes are computed too): the first layer's `W₀ q` once (`2D` per
    /// row) and `t·(W₀ q) + b` and `tanh` per lane; every further layer `2 · rows · cols` per
    /// lane, plus `tanh` per row and lane if hidden. Per node of non-zero weight:
    /// `u = G q` (`2D²`) and `s += w Gᵀu` (`2D² + 2D`). At the end `ε ⊙ q` and the sum (`2D`).
    pub fn flops_velocity(&self) -> fields::FlopCount {
        self.flops(false)
    }

    /// The arithmetic of one [`Ncds::velocity_and_jacobian_normalised`], counted as in
    /// [`Ncds::flops_velocity`]: the first layer also forms `(1 − y²) t` and the `D` tangents,
    /// every further layer runs `1 + D` streams (the tangents' `(1 − y²)` factor: 3 per row,
    /// lane and tangent), and per node the `2×2` products of the Jacobian's three terms.
    pub fn flops_velocity_and_jacobian(&self) -> fields::FlopCount {
        self.flops(true)
    }

    fn flops(&self, jacobian: bool) -> fields::FlopCount {
        let (d, lanes) = (D as u64, LANES as u64);
        let layers = &self.weights.layers;
        let last = layers.len() - 1;
        let streams = if jacobian { 1 + d } else { 1 };
        // First layer per row: W₀ q, then per lane t·wq + b and tanh (+ (1 − y²)·t and the D
        // tangents with the Jacobian).
        let per_lane = 2 + crate::fast::TANH_FLOPS + if jacobian { 3 + d } else { 0 };
        let mut block = layers[0].rows as u64 * (2 * d + lanes * per_lane);
        for (l, layer) in layers.iter().enumerate().skip(1) {
            let (r, c) = (layer.rows as u64, layer.cols as u64);
            block += streams * 2 * r * c * lanes;
            if l != last {
                block += r * lanes * crate::fast::TANH_FLOPS;
                if jacobian {
                    block += d * r * lanes * 3;
                }
            }
        }
        let nodes = self
            .lane_weights
            .iter()
            .flatten()
            .filter(|&&w| w != 0.0)
            .count() as u64;
        // Per node: G q and w·Gᵀ(G q) accumulated; with the Jacobian also GᵀG and, per
        // tangent j, ∂Gᵀ(Gq), ∂G q, Gᵀ(∂G q), two sums, the weight and the accumulation.
        let mv = 2 * d * d; // a D×D matrix times a vector, multiply-accumulates
        let tail = if jacobian {
            mv + (mv + 2 * d) + d * mv + d * (3 * mv + 2 * d + 2 * d)
        } else {
            mv + mv + 2 * d
        };
        let end = 2 * d + if jacobian { d * d } else { 0 };
        fields::FlopCount::arithmetic(self.lane_nodes.len() as u64 * block + nodes * tail + end)
    }

    /// The exact Jacobian `∂f/∂q` of the implemented (quadrature) field in normalised units;
    /// see [`Ncds::velocity_and_jacobian_normalised`].
    pub fn jacobian_normalised(&self, q: &Vector<D>) -> Matrix<D> {
        self.velocity_and_jacobian_normalised(q).1
    }

    /// The velocity and its exact Jacobian `∂f/∂q` (normalised units) in one pass,
    /// allocation-free: forward-mode differentiation through the network written out by hand,
    /// `∂f/∂q_j = −Σ_k w_k [GᵀG e_j + (∂G/∂q_j)ᵀ G q + Gᵀ (∂G/∂q_j) q] − ε_j e_j` with
    /// `G = G(t_k q)`. The nodes go through the network in blocks of [`LANES`] as in
    /// [`Ncds::velocity_normalised`]; each layer's weights serve the activations and the `D`
    /// tangents, so the pass costs about `D + 1` velocities.
    pub fn velocity_and_jacobian_normalised(&self, q: &Vector<D>) -> (Vector<D>, Matrix<D>) {
        self.velocity_and_jacobian_normalised_at(Isa::current(), q)
    }

    /// [`Ncds::velocity_and_jacobian_normalised`] compiled for `isa` (or the portable level
    /// where this CPU lacks it): the same bits on every level (tested).
    pub fn velocity_and_jacobian_normalised_at(
        &self,
        isa: Isa,
        q: &Vector<D>,
    ) -> (Vector<D>, Matrix<D>) {
        fields::with_isa!(
            isa,
            self.velocity_and_jacobian_v4(q),
            self.velocity_and_jacobian_v3(q),
            self.velocity_and_jacobian_body(Isa::Portable, q)
        )
    }

    /// [`Ncds::velocity_and_jacobian_normalised`] compiled for [`Isa::X86V4`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]
    fn velocity_and_jacobian_v4(&self, q: &Vector<D>) -> (Vector<D>, Matrix<D>) {
        self.velocity_and_jacobian_body(Isa::X86V4, q)
    }

    /// [`Ncds::velocity_and_jacobian_normalised`] compiled for [`Isa::X86V3`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn velocity_and_jacobian_v3(&self, q: &Vector<D>) -> (Vector<D>, Matrix<D>) {
        self.velocity_and_jacobian_body(Isa::X86V3, q)
    }

    /// [`Ncds::velocity_and_jacobian_normalised`]'s body at one level.
    #[inline(always)]
    fn velocity_and_jacobian_body(&self, isa: Isa, q: &Vector<D>) -> (Vector<D>, Matrix<D>) {
        let layers = &self.weights.layers;
        let last = layers.len() - 1;
        let mut s = Vector::<D>::zeros();
        let mut jac = Matrix::<D>::zeros();
        let (mut act_a, mut act_b) = ([0.0; MAX_WIDTH * LANES], [0.0; MAX_WIDTH * LANES]);
        let (mut tan_a, mut tan_b) = ([[0.0; MAX_WIDTH * LANES]; D], [[0.0; MAX_WIDTH * LANES]; D]);
        for (t_block, w_block) in self.lane_nodes.iter().zip(&self.lane_weights) {
            let (mut act, mut act_next) = (&mut act_a, &mut act_b);
            let (mut tan, mut tan_next) = (&mut tan_a, &mut tan_b);
            // First layer at c = t q: y = tanh(t (W₀ q) + b), ∂y/∂q_j = (1 − y²) t W₀[·][j].
            let first = &layers[0];
            for i in 0..first.rows {
                let row = &first.weight[i * D..(i + 1) * D];
                let wq = dot(row, q.as_slice());
                for lane in 0..LANES {
                    let t = t_block[lane];
                    let y = fast::tanh(t * wq + first.bias[i]);
                    act[i * LANES + lane] = y;
                    let dy = (1.0 - y * y) * t;
                    for j in 0..D {
                        tan[j][i * LANES + lane] = dy * row[j];
                    }
                }
            }
            for (l, layer) in layers.iter().enumerate().skip(1) {
                let (inputs, outputs) = (layer.cols * LANES, layer.rows * LANES);
                let hidden = l != last;
                dense_block(
                    isa,
                    layer,
                    &act[..inputs],
                    &mut act_next[..outputs],
                    if hidden { Post::Tanh } else { Post::Affine },
                );
                for j in 0..D {
                    let post = if hidden {
                        Post::TanhTangent(&act_next[..outputs])
                    } else {
                        Post::Linear
                    };
                    dense_block(
                        isa,
                        layer,
                        &tan[j][..inputs],
                        &mut tan_next[j][..outputs],
                        post,
                    );
                }
                std::mem::swap(&mut act, &mut act_next);
                std::mem::swap(&mut tan, &mut tan_next);
            }
            // act[(r·D + c)·LANES + lane] = G_lane[r][c], tan[j][…] = ∂G_lane/∂q_j.
            for lane in 0..LANES {
                let w = w_block[lane];
                if w == 0.0 {
                    continue;
                }
                let g = Matrix::<D>::from_fn(|r, c| act[(r * D + c) * LANES + lane]);
                let gq = g * q;
                s += (g.transpose() * gq) * w;
                let gtg = g.transpose() * g;
                for (j, tan_j) in tan.iter().enumerate() {
                    let dg = Matrix::<D>::from_fn(|r, c| tan_j[(r * D + c) * LANES + lane]);
                    let col = gtg.column(j) + dg.transpose() * gq + g.transpose() * (dg * q);
                    let mut cj = jac.column_mut(j);
                    cj += col * w;
                }
            }
        }
        (
            -(s + self.eps.component_mul(q)),
            -(jac + Matrix::<D>::from_diagonal(&self.eps)),
        )
    }
}

impl<const D: usize> VectorField<D> for Ncds<D> {
    fn velocity(&self, x: &Vector<D>) -> Result<Vector<D>, FieldError> {
        if !x.iter().all(|v| v.is_finite()) {
            return Err(FieldError::NonFiniteInput);
        }
        let n = &self.weights.normalisation;
        let v = self.velocity_normalised(&self.normalise(x)) * (n.scale / n.time_scale);
        if v.iter().all(|c| c.is_finite()) {
            Ok(v)
        } else {
            Err(FieldError::NonFiniteOutput {
                what: "the NCDS velocity",
            })
        }
    }

    fn jacobian(&self, x: &Vector<D>) -> Result<Matrix<D>, FieldError> {
        if !x.iter().all(|v| v.is_finite()) {
            return Err(FieldError::NonFiniteInput);
        }
        Ok(self.jacobian_normalised(&self.normalise(x)) / self.weights.normalisation.time_scale)
    }

    fn velocity_and_jacobian(&self, x: &Vector<D>) -> Result<(Vector<D>, Matrix<D>), FieldError> {
        if !x.iter().all(|v| v.is_finite()) {
            return Err(FieldError::NonFiniteInput);
        }
        let n = &self.weights.normalisation;
        let (v, j) = self.velocity_and_jacobian_normalised(&self.normalise(x));
        let v = v * (n.scale / n.time_scale);
        if v.iter().chain(j.iter()).all(|c| c.is_finite()) {
            Ok((v, j / n.time_scale))
        } else {
            Err(FieldError::NonFiniteOutput {
                what: "the NCDS velocity and Jacobian",
            })
        }
    }
}

impl<const D: usize> ContractiveSystem<D> for Ncds<D> {
    fn attractor(&self) -> Vector<D> {
        self.goal
    }

    /// The model Jacobian's symmetric part is at most `−min ε` (normalised), i.e. a claimed
    /// rate of `min ε / time_scale` per second. Whether the implemented field reaches it is
    /// what the contraction audit measures.
    fn claimed_rate(&self) -> Option<f64> {
        Some(self.eps.min() / self.weights.normalisation.time_scale)
    }
}

#[cfg(test)]
mod tests;
