//! The training loss of docs/method.md §1 and its exact gradient as one candle operation.
//!
//! Composed of candle's own tensor operations, one epoch cost ≈ 0.25–0.55 s, most of it in the
//! fixed cost of each operation and in zeroed buffers, not in arithmetic. This operation takes
//! the whole Jacobian network at once: the batch's samples go through it in chunks of
//! [`CHUNK`] samples (all their quadrature nodes), forward and then backward while the chunk's
//! activations are still in cache, with `faer`'s matrix products (run-time dispatched SIMD
//! kernels) and the vectorisable `tanh`. Chunks are grouped into tasks of a fixed size that run
//! in parallel (`rayon`); each task's partial gradient is summed in task order, so the result
//! does not depend on the number of threads.
//!
//! The operation maps `(batch, θ, ε)` to the mean squared velocity error of each group of
//! samples (the clean and the noisy states of `L_Jac` and `L_noise`). The gradient is computed
//! in the forward call (it needs the error of each sample, known only there) and kept per
//! group, so the backward call only combines the groups with the incoming cotangent. It gives
//! no gradient for the batch (data, not parameters).

use std::sync::Mutex;

use candle_core::{CpuStorage, CustomOp3, Error, Layout, Result, Shape, Tensor};
use faer::{Accum, MatMut, MatRef, Par};
use fields::simd::Isa;
use rayon::prelude::*;

/// Samples per chunk (with 8 nodes: 256 network rows, whose activations stay in L2).
pub(crate) const CHUNK: usize = 32;
/// Chunks per parallel task: the unit whose partial gradient is summed in a fixed order.
const CHUNKS_PER_TASK: usize = 4;

/// The element types the operation runs in.
trait Real:
    Copy
    + Send
    + Sync
    + Default
    + 'static
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
{
    const ONE: Self;
    fn tanh(self) -> Self;
    fn to_f64(self) -> f64;
    fn from_f64(v: f64) -> Self;
    /// `dst (+)= lhs · rhs` with faer on the current thread.
    fn matmul(dst: MatMut<'_, Self>, accum: Accum, lhs: MatRef<'_, Self>, rhs: MatRef<'_, Self>);
    /// Wraps a vector in candle's storage.
    fn storage(v: Vec<Self>) -> CpuStorage;
}

macro_rules! real {
    ($t:ty, $tanh:expr, $variant:ident) => {
        impl Real for $t {
            const ONE: Self = 1.0;
            #[inline(always)]
            fn tanh(self) -> Self {
                $tanh(self)
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn from_f64(v: f64) -> Self {
                v as $t
            }
            fn matmul(
                dst: MatMut<'_, Self>,
                accum: Accum,
                lhs: MatRef<'_, Self>,
                rhs: MatRef<'_, Self>,
            ) {
                faer::linalg::matmul::matmul(dst, accum, lhs, rhs, 1.0, Par::Seq);
            }
            fn storage(v: Vec<Self>) -> CpuStorage {
                CpuStorage::$variant(v)
            }
        }
    };
}
real!(f32, crate::fast::tanh_f32, F32);
real!(f64, f64::tanh, F64);

/// The network's shape and the quadrature.
#[derive(Debug, Clone)]
pub(crate) struct Architecture {
    /// State dimension `D`.
    pub dim: usize,
    /// Layer sizes from the input to the output: `D`, the hidden widths, `D²`.
    pub sizes: Vec<usize>,
    /// Gauss–Legendre nodes on `[0, 1]`.
    pub nodes: Vec<f64>,
    /// Their weights.
    pub node_weights: Vec<f64>,
}

impl Architecture {
    /// Offsets of each layer's weight (`rows × cols`, row-major) and bias in the flat `θ`.
    fn offsets(&self) -> Vec<(usize, usize)> {
        let mut at = 0;
        self.sizes
            .windows(2)
            .map(|w| {
                let o = (at, at + w[1] * w[0]);
                at += w[1] * w[0] + w[1];
                o
            })
            .collect()
    }

    /// Length of the flat parameter vector `θ`.
    pub fn parameters(&self) -> usize {
        self.sizes.windows(2).map(|w| w[1] * w[0] + w[1]).sum()
    }
}

/// What the forward call leaves for the backward call: per group, `∂ loss_g / ∂θ` and
/// `∂ loss_g / ∂ε`.
#[derive(Debug, Clone, Default)]
struct Stash {
    theta: Vec<Vec<f64>>,
    eps: Vec<Vec<f64>>,
}

/// The fused loss: inputs `batch` of shape `(B, 2D + 1)` (each row: the state `x`, the target
/// velocity `v`, the group index as a number), the flat parameters `θ` (per layer the
/// row-major weight, then the bias) and `ε` of shape `(D)`; output of shape `(groups)`: each
/// group's mean of `|f(x) − v|²` with `f(x) = −(Σ_k w_k G(t_k x)ᵀ G(t_k x) x + ε ⊙ x)`
/// (docs/method.md §1). An empty group's mean is 0 with a zero gradient.
pub(crate) struct FusedLoss {
    arch: Architecture,
    groups: usize,
    stash: Mutex<Option<Stash>>,
}

impl FusedLoss {
    pub fn new(arch: Architecture, groups: usize) -> Self {
        Self {
            arch,
            groups,
            stash: Mutex::new(None),
        }
    }
}

fn contiguous<'a, T>(v: &'a [T], layout: &Layout, what: &str) -> Result<&'a [T]> {
    let (start, end) = layout
        .contiguous_offsets()
        .ok_or_else(|| Error::Msg(format!("fused loss: {what} is not contiguous")))?;
    Ok(&v[start..end])
}

/// One task's share: the weighted error sum and the gradient of its samples (all of one
/// group), with scratch space reused from chunk to chunk.
struct Partial {
    group: usize,
    loss: f64,
    theta: Vec<f64>,
    eps: Vec<f64>,
}

struct Task<'a, T> {
    arch: &'a Architecture,
    offsets: &'a [(usize, usize)],
    theta: &'a [T],
    eps: &'a [f64],
    batch: &'a [T],
    cols: usize,
}

impl<T: Real> Task<'_, T> {
    /// Error sum and gradient over `samples` (row indices of the batch), each error weighted
    /// by `weight`, compiled for [`Isa::current`] (the same bits on every level).
    fn run(&self, group: usize, samples: &[usize], weight: f64) -> Partial {
        self.run_at(Isa::current(), group, samples, weight)
    }

    /// [`Task::run`] compiled for `isa`, or the portable level where this CPU lacks it.
    fn run_at(&self, isa: Isa, group: usize, samples: &[usize], weight: f64) -> Partial {
        fields::with_isa!(
            isa,
            self.run_v3(group, samples, weight),
            self.run_body(group, samples, weight)
        )
    }

    /// [`Task::run`] compiled for [`Isa::X86V3`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn run_v3(&self, group: usize, samples: &[usize], weight: f64) -> Partial {
        self.run_body(group, samples, weight)
    }

    /// [`Task::run`]'s body at one level.
    #[inline(always)]
    fn run_body(&self, group: usize, samples: &[usize], weight: f64) -> Partial {
        let a = self.arch;
        let (d, k) = (a.dim, a.nodes.len());
        let layers = a.sizes.len() - 1;
        let max_rows = CHUNK * k;
        let widest = a.sizes.iter().copied().max().unwrap_or(0);
        let mut input = vec![T::default(); max_rows * d];
        let mut acts: Vec<Vec<T>> = a.sizes[1..]
            .iter()
            .map(|&n| vec![T::default(); max_rows * n])
            .collect();
        let (mut grad_a, mut grad_b) = (
            vec![T::default(); max_rows * widest],
            vec![T::default(); max_rows * widest],
        );
        let mut theta_grad = vec![T::default(); self.theta.len()];
        let mut bias_acc = vec![0.0f64; self.theta.len()];
        let mut eps_grad = vec![0.0; d];
        let mut loss = 0.0;
        let (mut g, mut u, mut du, mut s) =
            (vec![0.0; d * d], vec![0.0; d], vec![0.0; d], vec![0.0; d]);
        for chunk in samples.chunks(CHUNK) {
            let rows = chunk.len() * k;
            for (c, &i) in chunk.iter().enumerate() {
                let x = &self.batch[i * self.cols..i * self.cols + d];
                for (n, &t) in a.nodes.iter().enumerate() {
                    let row = &mut input[(c * k + n) * d..(c * k + n + 1) * d];
                    for (r, &xj) in row.iter_mut().zip(x) {
                        *r = T::from_f64(t * xj.to_f64());
                    }
                }
            }
            // Forward: every layer's output kept for the backward pass.
            for l in 0..layers {
                let (cols, out) = (a.sizes[l], a.sizes[l + 1]);
                let (w_at, b_at) = self.offsets[l];
                let w = MatRef::from_row_major_slice(&self.theta[w_at..b_at], out, cols);
                let bias = &self.theta[b_at..b_at + out];
                let (before, after) = acts.split_at_mut(l);
                let h_in: &[T] = if l == 0 {
                    &input[..rows * cols]
                } else {
                    &before[l - 1][..rows * cols]
                };
                let z = &mut after[0][..rows * out];
                T::matmul(
                    MatMut::from_row_major_slice_mut(z, rows, out),
                    Accum::Replace,
                    MatRef::from_row_major_slice(h_in, rows, cols),
                    w.transpose(),
                );
                let hidden = l + 1 < layers;
                for row in z.chunks_exact_mut(out) {
                    if hidden {
                        for (v, &b) in row.iter_mut().zip(bias) {
                            *v = (*v + b).tanh();
                        }
                    } else {
                        for (v, &b) in row.iter_mut().zip(bias) {
                            *v = *v + b;
                        }
                    }
                }
            }
            // The velocity, its error, and the cotangent of the output layer.
            let out = &acts[layers - 1];
            let d_out = &mut grad_a[..rows * d * d];
            for (c, &i) in chunk.iter().enumerate() {
                let row = &self.batch[i * self.cols..(i + 1) * self.cols];
                let (x, v) = (&row[..d], &row[d..2 * d]);
                s.iter_mut().for_each(|v| *v = 0.0);
                for (n, &wk) in a.node_weights.iter().enumerate() {
                    let o = &out[(c * k + n) * d * d..(c * k + n + 1) * d * d];
                    for (gi, &oi) in g.iter_mut().zip(o) {
                        *gi = oi.to_f64();
                    }
                    for (ii, ui) in u.iter_mut().enumerate() {
                        *ui = (0..d).map(|j| g[ii * d + j] * x[j].to_f64()).sum();
                    }
                    for (j, sj) in s.iter_mut().enumerate() {
                        *sj += wk * (0..d).map(|ii| g[ii * d + j] * u[ii]).sum::<f64>();
                    }
                }
                // r = f − v with f = −(S + ε ⊙ x); d loss / dS = −2 r · weight.
                let mut e = 0.0;
                for j in 0..d {
                    let xj = x[j].to_f64();
                    let r = -(s[j] + self.eps[j] * xj) - v[j].to_f64();
                    e += r * r;
                    s[j] = -2.0 * weight * r; // now dS
                    eps_grad[j] += s[j] * xj;
                }
                loss += weight * e;
                for (n, &wk) in a.node_weights.iter().enumerate() {
                    let at = (c * k + n) * d * d;
                    for (gi, &oi) in g.iter_mut().zip(&out[at..at + d * d]) {
                        *gi = oi.to_f64();
                    }
                    // s_j = Σ_i G_ij u_i, u_i = Σ_j G_ij x_j:
                    // dG_ij = ds_j u_i + du_i x_j with ds = w_k dS, du_i = Σ_j G_ij ds_j.
                    for ii in 0..d {
                        u[ii] = (0..d).map(|j| g[ii * d + j] * x[j].to_f64()).sum();
                        du[ii] = (0..d).map(|j| g[ii * d + j] * wk * s[j]).sum();
                    }
                    for ii in 0..d {
                        for j in 0..d {
                            d_out[at + ii * d + j] =
                                T::from_f64(wk * s[j] * u[ii] + du[ii] * x[j].to_f64());
                        }
                    }
                }
            }
            // Backward through the layers: grad_a holds the cotangent of the current layer's
            // pre-activation, grad_b receives that of its input.
            for l in (0..layers).rev() {
                let (cols, out) = (a.sizes[l], a.sizes[l + 1]);
                let (w_at, b_at) = self.offsets[l];
                if l + 1 < layers {
                    // Through tanh: dz = dh (1 − h²).
                    for (gz, &h) in grad_a[..rows * out].iter_mut().zip(&acts[l][..rows * out]) {
                        *gz = *gz * (T::ONE - h * h);
                    }
                }
                let dz = &grad_a[..rows * out];
                for row in dz.chunks_exact(out) {
                    for (acc, &v) in bias_acc[b_at..b_at + out].iter_mut().zip(row) {
                        *acc += v.to_f64();
                    }
                }
                let h_in: &[T] = if l == 0 {
                    &input[..rows * cols]
                } else {
                    &acts[l - 1][..rows * cols]
                };
                let dz_m = MatRef::from_row_major_slice(dz, rows, out);
                T::matmul(
                    MatMut::from_row_major_slice_mut(&mut theta_grad[w_at..b_at], out, cols),
                    Accum::Add,
                    dz_m.transpose(),
                    MatRef::from_row_major_slice(h_in, rows, cols),
                );
                if l > 0 {
                    T::matmul(
                        MatMut::from_row_major_slice_mut(&mut grad_b[..rows * cols], rows, cols),
                        Accum::Replace,
                        dz_m,
                        MatRef::from_row_major_slice(&self.theta[w_at..b_at], out, cols),
                    );
                    std::mem::swap(&mut grad_a, &mut grad_b);
                }
            }
        }
        let mut theta: Vec<f64> = theta_grad.iter().map(|v| v.to_f64()).collect();
        for (l, &(_, b_at)) in self.offsets.iter().enumerate() {
            let out = a.sizes[l + 1];
            theta[b_at..b_at + out].copy_from_slice(&bias_acc[b_at..b_at + out]);
        }
        Partial {
            group,
            loss,
            theta,
            eps: eps_grad,
        }
    }
}

impl FusedLoss {
    fn forward<T: Real>(&self, batch: &[T], theta: &[T], eps: &[T]) -> Result<Vec<T>> {
        let a = &self.arch;
        let d = a.dim;
        let cols = 2 * d + 1;
        let bad = |m: String| Err(Error::Msg(format!("fused loss: {m}")));
        if !batch.len().is_multiple_of(cols) {
            return bad(format!(
                "a batch of {} values is not rows of {cols}",
                batch.len()
            ));
        }
        if theta.len() != a.parameters() {
            return bad(format!(
                "{} parameters for a network of {}",
                theta.len(),
                a.parameters()
            ));
        }
        if eps.len() != d || a.sizes.first() != Some(&d) || a.sizes.last() != Some(&(d * d)) {
            return bad(format!("ε of length {} for dimension {d}", eps.len()));
        }
        let mut members: Vec<Vec<usize>> = vec![Vec::new(); self.groups];
        for (i, row) in batch.chunks_exact(cols).enumerate() {
            let g = row[2 * d].to_f64();
            if !(g >= 0.0 && g.fract() == 0.0 && (g as usize) < self.groups) {
                return bad(format!("row {i} names group {g} of {}", self.groups));
            }
            members[g as usize].push(i);
        }
        let offsets = a.offsets();
        let eps64: Vec<f64> = eps.iter().map(|v| v.to_f64()).collect();
        let task = Task {
            arch: a,
            offsets: &offsets,
            theta,
            eps: &eps64,
            batch,
            cols,
        };
        let jobs: Vec<(usize, &[usize], f64)> = members
            .iter()
            .enumerate()
            .flat_map(|(g, m)| {
                let weight = 1.0 / m.len().max(1) as f64;
                m.chunks(CHUNK * CHUNKS_PER_TASK)
                    .map(move |s| (g, s, weight))
            })
            .collect();
        let partials: Vec<Partial> = jobs
            .par_iter()
            .map(|&(g, s, w)| task.run(g, s, w))
            .collect();
        let mut stash = Stash {
            theta: vec![vec![0.0; theta.len()]; self.groups],
            eps: vec![vec![0.0; d]; self.groups],
        };
        let mut losses = vec![0.0; self.groups];
        for p in &partials {
            losses[p.group] += p.loss;
            for (acc, v) in stash.theta[p.group].iter_mut().zip(&p.theta) {
                *acc += v;
            }
            for (acc, v) in stash.eps[p.group].iter_mut().zip(&p.eps) {
                *acc += v;
            }
        }
        *self
            .stash
            .lock()
            .map_err(|_| Error::Msg("fused loss: poisoned stash".into()))? = Some(stash);
        Ok(losses.into_iter().map(T::from_f64).collect())
    }
}

impl CustomOp3 for FusedLoss {
    fn name(&self) -> &'static str {
        "sdt-ncds-fused-loss"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let out = match (s1, s2, s3) {
            (CpuStorage::F32(b), CpuStorage::F32(t), CpuStorage::F32(e)) => {
                f32::storage(self.forward(
                    contiguous(b, l1, "the batch")?,
                    contiguous(t, l2, "θ")?,
                    contiguous(e, l3, "ε")?,
                )?)
            }
            (CpuStorage::F64(b), CpuStorage::F64(t), CpuStorage::F64(e)) => {
                f64::storage(self.forward(
                    contiguous(b, l1, "the batch")?,
                    contiguous(t, l2, "θ")?,
                    contiguous(e, l3, "ε")?,
                )?)
            }
            _ => {
                return Err(Error::Msg(
                    "fused loss: f32 or f64 inputs of one type".into(),
                ));
            }
        };
        Ok((out, Shape::from(self.groups)))
    }

    fn bwd(
        &self,
        _batch: &Tensor,
        theta: &Tensor,
        eps: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let stash = self
            .stash
            .lock()
            .map_err(|_| Error::Msg("fused loss: poisoned stash".into()))?
            .clone()
            .ok_or_else(|| Error::Msg("fused loss: backward before forward".into()))?;
        let g = grad_res
            .to_dtype(candle_core::DType::F64)?
            .to_vec1::<f64>()?;
        let combine = |parts: &[Vec<f64>], len: usize| -> Vec<f64> {
            let mut out = vec![0.0; len];
            for (part, &gi) in parts.iter().zip(&g) {
                for (o, v) in out.iter_mut().zip(part) {
                    *o += gi * v;
                }
            }
            out
        };
        let dt = Tensor::from_vec(
            combine(&stash.theta, theta.elem_count()),
            theta.shape(),
            theta.device(),
        )?
        .to_dtype(theta.dtype())?;
        let de = Tensor::from_vec(
            combine(&stash.eps, eps.elem_count()),
            eps.shape(),
            eps.device(),
        )?
        .to_dtype(eps.dtype())?;
        Ok((None, Some(dt), Some(de)))
    }
}

#[cfg(test)]
mod tests;
