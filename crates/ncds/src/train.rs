//! Training with `candle` (CPU): the losses of docs/method.md §1 in velocity space with normalised
//! time (one time unit = one mean demonstration step, so the loss equals the paper's one-step
//! displacement loss), Adam with step decay, seeded mini-batches.

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use fields::Trajectory;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::NcdsError;
use crate::fused::{Architecture, FusedLoss};
use crate::model::{Layer, NcdsWeights, Normalisation};
use crate::quadrature::gauss_legendre_unit;

/// Changes whenever the trainer's arithmetic changes (not its settings, which
/// [`TrainConfig`] carries): caches of trained models include it in their key, so a model is
/// never reused across trainers that would not reproduce it. 2: the fused f32 bias-tanh;
/// 3: the whole loss and its gradient as one operation (`fused`).
pub const TRAINER_REVISION: u32 = 3;

/// Training settings (defaults: the paper's, see `docs/decisions/` for the choices it leaves open).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    /// Hidden layer widths of `G_θ` (paper: two layers of 100).
    pub hidden: Vec<usize>,
    /// Gauss–Legendre nodes of the line integral.
    pub quadrature_nodes: usize,
    /// Lower bound of every `ε_i` (normalised units per normalised time).
    pub eps_floor: f64,
    /// Epochs (paper: 1000).
    pub epochs: usize,
    /// Initial learning rate (paper: 1e-3).
    pub learning_rate: f64,
    /// The learning rate is multiplied by `decay_factor` every `decay_every` epochs (paper: 0.1, 250).
    pub decay_every: usize,
    /// See `decay_every`.
    pub decay_factor: f64,
    /// Mini-batch size.
    pub batch_size: usize,
    /// Weight of `L_ε` (paper: 1e-3).
    pub beta_eps: f64,
    /// Weight of `L_noise` (paper: 1.0).
    pub beta_noise: f64,
    /// Standard deviation of the noise orthogonal to the motion (normalised units).
    pub noise_std: f64,
    /// Resample every demonstration to this many points (paper: 1000); `None` keeps them.
    pub resample: Option<usize>,
    /// Repeat each demonstration's final state this many times (paper, robot skills: 20).
    pub repeat_final: usize,
    /// Seed of initialisation, shuffling and noise.
    pub seed: u64,
    /// Train in f64 instead of f32 (slower; for tests against the inference path).
    pub double_precision: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            hidden: vec![100, 100],
            quadrature_nodes: 8,
            eps_floor: 1e-5,
            epochs: 1000,
            learning_rate: 1e-3,
            decay_every: 250,
            decay_factor: 0.1,
            batch_size: 1000,
            beta_eps: 1e-3,
            beta_noise: 1.0,
            noise_std: 0.001,
            resample: Some(1000),
            repeat_final: 0,
            seed: 0,
            double_precision: false,
        }
    }
}

/// What training did.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainReport {
    /// Mean total loss of each epoch.
    pub loss_history: Vec<f64>,
    /// Last epoch's mean `L_Jac`, `L_noise`, `L_ε`.
    pub final_components: [f64; 3],
    /// Number of training pairs.
    pub samples: usize,
}

/// The training pairs in normalised units: states, target velocities, motion directions and
/// the step length of each pair (in normalised time).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSet {
    /// State dimension.
    pub dim: usize,
    /// Normalisation derived from the demonstrations.
    pub normalisation: Normalisation,
    /// `x_t` (flat, normalised).
    pub states: Vec<f64>,
    /// `(x_{t+1} − x_t) / Δs_t` (flat, normalised).
    pub velocities: Vec<f64>,
    /// Unit direction of motion (zero where the demonstration rests).
    pub directions: Vec<f64>,
    /// `Δs_t`, the step in normalised time.
    pub steps: Vec<f64>,
}

impl TrainingSet {
    /// Builds the pairs from demonstrations (all of one dimension, at least two samples each).
    pub fn new(demos: &[Trajectory], config: &TrainConfig) -> Result<Self, NcdsError> {
        let bad = |m: String| NcdsError::InvalidData(m);
        let first = demos
            .first()
            .ok_or_else(|| bad("no demonstrations".into()))?;
        let dim = first.dim();
        let mut resampled = Vec::with_capacity(demos.len());
        for (i, d) in demos.iter().enumerate() {
            if d.dim() != dim {
                return Err(bad(format!(
                    "demonstration {i} has dimension {}, not {dim}",
                    d.dim()
                )));
            }
            let d = match config.resample {
                Some(n) => d
                    .resample(n)
                    .map_err(|e| bad(format!("demonstration {i}: {e}")))?,
                None if d.len() >= 2 => d.clone(),
                None => return Err(bad(format!("demonstration {i} has fewer than 2 samples"))),
            };
            resampled.push(d);
        }
        let (goal, scale) = fields::goal_and_scale(&resampled)
            .ok_or_else(|| bad("the demonstrations do not move".into()))?;
        let (mut total_time, mut total_steps) = (0.0, 0usize);
        for d in &resampled {
            total_time += d.duration();
            total_steps += d.len() - 1;
        }
        let time_scale = total_time / total_steps as f64;
        let mut set = Self {
            dim,
            normalisation: Normalisation {
                goal: goal.clone(),
                scale,
                time_scale,
            },
            states: Vec::new(),
            velocities: Vec::new(),
            directions: Vec::new(),
            steps: Vec::new(),
        };
        for d in &resampled {
            let n = d.len();
            let norm = |i: usize| -> Vec<f64> {
                d.states()
                    .get(i)
                    .iter()
                    .zip(&goal)
                    .map(|(v, g)| (v - g) / scale)
                    .collect()
            };
            let mut push = |a: &[f64], b: &[f64], ds: f64| {
                let diff: Vec<f64> = b.iter().zip(a).map(|(b, a)| b - a).collect();
                let len = diff.iter().map(|v| v * v).sum::<f64>().sqrt();
                set.states.extend_from_slice(a);
                set.velocities.extend(diff.iter().map(|v| v / ds));
                set.directions
                    .extend(diff.iter().map(|v| if len > 1e-12 { v / len } else { 0.0 }));
                set.steps.push(ds);
            };
            for i in 0..n - 1 {
                push(
                    &norm(i),
                    &norm(i + 1),
                    (d.times()[i + 1] - d.times()[i]) / time_scale,
                );
            }
            let end = norm(n - 1);
            for _ in 0..config.repeat_final {
                push(&end, &end, 1.0);
            }
        }
        Ok(set)
    }

    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// Whether there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }
}

struct Params {
    weights: Vec<Var>,
    biases: Vec<Var>,
    eps_raw: Var,
}

fn softplus(x: &Tensor) -> candle_core::Result<Tensor> {
    x.relu()? + x.abs()?.neg()?.exp()?.affine(1.0, 1.0)?.log()?
}

struct Graph {
    nodes: Tensor,
    node_weights: Tensor,
    eps_floor: f64,
    k: usize,
}

impl Graph {
    fn eps(&self, p: &Params) -> candle_core::Result<Tensor> {
        eps_of(p.eps_raw.as_tensor(), self.eps_floor)
    }

    /// `f(x)` for a batch `x` of shape `(B, D)`.
    fn forward(&self, p: &Params, x: &Tensor) -> candle_core::Result<Tensor> {
        let (b, d) = x.dims2()?;
        let c = x
            .unsqueeze(1)?
            .broadcast_mul(&self.nodes)?
            .reshape((b * self.k, d))?;
        let mut h = c;
        let last = p.weights.len() - 1;
        for (l, (w, bias)) in p.weights.iter().zip(&p.biases).enumerate() {
            let z = h
                .matmul(&w.as_tensor().t()?)?
                .broadcast_add(bias.as_tensor())?;
            h = if l < last { z.tanh()? } else { z };
        }
        let g = h.reshape((b, self.k, d, d))?;
        let q = x.reshape((b, 1, 1, d))?;
        let u = g.broadcast_mul(&q)?.sum(3)?; // u_i = Σ_j G_ij q_j
        let s = g.broadcast_mul(&u.unsqueeze(3)?)?.sum(2)?; // s_j = Σ_i G_ij u_i
        let s = s.broadcast_mul(&self.node_weights)?.sum(1)?;
        (s + x.broadcast_mul(&self.eps(p)?)?)?.neg()
    }
}

/// `ε = softplus(ε_raw) + floor`.
pub(crate) fn eps_of(eps_raw: &Tensor, floor: f64) -> candle_core::Result<Tensor> {
    softplus(eps_raw)?.affine(1.0, floor)
}

/// `L_ε = Σ_{i>0} (ε_i − ε_0)²`.
fn eps_loss(eps: &Tensor) -> candle_core::Result<Tensor> {
    let dim = eps.dims1()?;
    if dim < 2 {
        return eps.zeros_like()?.sum_all();
    }
    let first = eps.narrow(0, 0, 1)?;
    eps.narrow(0, 1, dim - 1)?
        .broadcast_sub(&first)?
        .sqr()?
        .sum_all()
}

/// Trains an NCDS on demonstrations. `progress` is called after every epoch with the epoch
/// (0-based) and its mean loss. Deterministic for a given config and data.
pub fn train(
    demos: &[Trajectory],
    config: &TrainConfig,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<(NcdsWeights, TrainReport), NcdsError> {
    let bad = |m: &str| Err(NcdsError::InvalidConfig(m.to_string()));
    if config.epochs == 0 || config.batch_size == 0 || config.decay_every == 0 {
        return bad("epochs, batch_size and decay_every must be positive");
    }
    if !(config.learning_rate > 0.0
        && config.noise_std >= 0.0
        && config.beta_eps >= 0.0
        && config.beta_noise >= 0.0)
    {
        return bad("learning_rate must be positive; noise_std and the betas non-negative");
    }
    let data = TrainingSet::new(demos, config)?;
    let dim = data.dim;
    let init = NcdsWeights::initial(
        dim,
        &config.hidden,
        config.quadrature_nodes,
        config.eps_floor,
        data.normalisation.clone(),
        config.seed,
    )?;
    let dev = Device::Cpu;
    let dtype = if config.double_precision {
        DType::F64
    } else {
        DType::F32
    };
    let tensor = |v: &[f64], shape: &[usize]| -> candle_core::Result<Tensor> {
        Tensor::from_slice(v, shape, &dev)?.to_dtype(dtype)
    };
    // Every layer's weight and bias in one flat vector: the fused loss's `θ`.
    let flat: Vec<f64> = init
        .layers
        .iter()
        .flat_map(|l| l.weight.iter().chain(&l.bias).copied())
        .collect();
    let theta = Var::from_tensor(&tensor(&flat, &[flat.len()])?)?;
    let eps_raw = Var::from_tensor(&tensor(&init.eps_raw, &[dim])?)?;
    let (t, w) = gauss_legendre_unit(
        std::num::NonZeroUsize::new(config.quadrature_nodes)
            .ok_or_else(|| NcdsError::InvalidConfig("no quadrature nodes".into()))?,
    );
    let mut sizes = vec![dim];
    sizes.extend(init.layers.iter().map(|l| l.rows));
    let arch = Architecture {
        dim,
        sizes,
        nodes: t,
        node_weights: w,
    };
    let mut opt = AdamW::new(
        vec![theta.clone(), eps_raw.clone()],
        ParamsAdamW {
            lr: config.learning_rate,
            weight_decay: 0.0,
            ..ParamsAdamW::default()
        },
    )?;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed.wrapping_add(0x5eed));
    let n = data.len();
    let mut order: Vec<usize> = (0..n).collect();
    let mut report = TrainReport {
        loss_history: Vec::with_capacity(config.epochs),
        final_components: [0.0; 3],
        samples: n,
    };
    let (mut clean, mut noisy) = (Vec::new(), Vec::new());
    for epoch in 0..config.epochs {
        let decays = (epoch / config.decay_every) as i32;
        opt.set_learning_rate(config.learning_rate * config.decay_factor.powi(decays));
        order.shuffle(&mut rng);
        let mut sums = [0.0; 4];
        for (batch, chunk) in order.chunks(config.batch_size).enumerate() {
            // Rows of the fused loss's batch: state, target velocity, group (0 clean, 1 noisy).
            clean.clear();
            noisy.clear();
            for &i in chunk {
                let x = &data.states[i * dim..(i + 1) * dim];
                let v = &data.velocities[i * dim..(i + 1) * dim];
                let d = &data.directions[i * dim..(i + 1) * dim];
                clean.extend_from_slice(x);
                clean.extend_from_slice(v);
                clean.push(0.0);
                // Noise orthogonal to the direction of motion: z − (z·d) d.
                let z: Vec<f64> = (0..dim).map(|_| StandardNormal.sample(&mut rng)).collect();
                let zd: f64 = z.iter().zip(d).map(|(a, b)| a * b).sum();
                let noise: Vec<f64> = (0..dim)
                    .map(|c| config.noise_std * (z[c] - zd * d[c]))
                    .collect();
                noisy.extend(x.iter().zip(&noise).map(|(x, e)| x + e));
                // x_{t+1} − x̃_t = (x_{t+1} − x_t) − noise, per unit of normalised time.
                noisy.extend(v.iter().zip(&noise).map(|(v, e)| v - e / data.steps[i]));
                noisy.push(1.0);
            }
            if config.beta_noise > 0.0 {
                clean.extend_from_slice(&noisy);
            }
            let rows = clean.len() / (2 * dim + 1);
            let batch_t = tensor(&clean, &[rows, 2 * dim + 1])?;
            let eps = eps_of(eps_raw.as_tensor(), config.eps_floor)?;
            let losses =
                batch_t.apply_op3(theta.as_tensor(), &eps, FusedLoss::new(arch.clone(), 2))?;
            let (l_jac, l_noise) = (losses.get(0)?, losses.get(1)?);
            let l_eps = eps_loss(&eps)?;
            let total = ((&l_jac + l_noise.affine(config.beta_noise, 0.0)?)?
                + l_eps.affine(config.beta_eps, 0.0)?)?;
            let value = total.to_dtype(DType::F64)?.to_scalar::<f64>()?;
            if !value.is_finite() {
                return Err(NcdsError::NonFiniteLoss { epoch, batch });
            }
            opt.backward_step(&total)?;
            let weight = chunk.len() as f64 / n as f64;
            for (s, t) in sums.iter_mut().zip([&total, &l_jac, &l_noise, &l_eps]) {
                *s += weight * t.to_dtype(DType::F64)?.to_scalar::<f64>()?;
            }
        }
        report.loss_history.push(sums[0]);
        report.final_components = [sums[1], sums[2], sums[3]];
        progress(epoch, sums[0]);
    }
    let export = |v: &Var| -> candle_core::Result<Vec<f64>> {
        v.as_tensor()
            .to_dtype(DType::F64)?
            .flatten_all()?
            .to_vec1::<f64>()
    };
    let trained = export(&theta)?;
    let mut at = 0;
    let layers = init
        .layers
        .iter()
        .map(|l| {
            let (w, b) = (l.rows * l.cols, l.rows);
            let layer = Layer {
                rows: l.rows,
                cols: l.cols,
                weight: trained[at..at + w].to_vec(),
                bias: trained[at + w..at + w + b].to_vec(),
            };
            at += w + b;
            layer
        })
        .collect();
    let weights = NcdsWeights {
        layers,
        eps_raw: export(&eps_raw)?,
        ..init
    };
    weights.validate()?;
    Ok((weights, report))
}

/// The candle forward pass of `weights` at normalised points (flat, `D` per point), in f64,
/// with the input gradient of `Σ f_i · cotangent_i` — the reference the hand-written inference
/// path and its Jacobian are tested against.
pub fn reference_forward(
    weights: &NcdsWeights,
    points: &[f64],
    cotangent: &[f64],
) -> Result<(Vec<f64>, Vec<f64>), NcdsError> {
    let dev = Device::Cpu;
    let dim = weights.dim;
    let m = points.len() / dim;
    let var = |v: &[f64], shape: &[usize]| Var::from_tensor(&Tensor::from_slice(v, shape, &dev)?);
    let params = Params {
        weights: weights
            .layers
            .iter()
            .map(|l| var(&l.weight, &[l.rows, l.cols]))
            .collect::<candle_core::Result<_>>()?,
        biases: weights
            .layers
            .iter()
            .map(|l| var(&l.bias, &[l.rows]))
            .collect::<candle_core::Result<_>>()?,
        eps_raw: var(&weights.eps_raw, &[dim])?,
    };
    let k = weights.quadrature_nodes;
    let (t, w) = gauss_legendre_unit(
        std::num::NonZeroUsize::new(k)
            .ok_or_else(|| NcdsError::InvalidModel("no quadrature nodes".into()))?,
    );
    let graph = Graph {
        nodes: Tensor::from_slice(&t, (1, k, 1), &dev)?,
        node_weights: Tensor::from_slice(&w, (1, k, 1), &dev)?,
        eps_floor: weights.eps_floor,
        k,
    };
    let x = var(points, &[m, dim])?;
    let f = graph.forward(&params, x.as_tensor())?;
    let ct = Tensor::from_slice(cotangent, (m, dim), &dev)?;
    let grads = (&f * ct)?.sum_all()?.backward()?;
    let gx = grads
        .get(x.as_tensor())
        .ok_or_else(|| NcdsError::Backend("no gradient for the input".into()))?;
    Ok((f.flatten_all()?.to_vec1()?, gx.flatten_all()?.to_vec1()?))
}

/// Candle's composed operations for what [`crate::fused::FusedLoss`] computes in one: each
/// group's mean squared velocity error over `batch` (rows of state, target velocity, group),
/// and the gradients of `Σ_g cotangent_g · loss_g` with respect to the flat `θ` (layer by
/// layer, weight then bias) and to the raw `ε`. f64 throughout.
#[cfg(test)]
pub(crate) fn reference_group_losses(
    weights: &NcdsWeights,
    batch: &[f64],
    cotangent: &[f64],
) -> candle_core::Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let dev = Device::Cpu;
    let dim = weights.dim;
    let cols = 2 * dim + 1;
    let rows = batch.len() / cols;
    let var = |v: &[f64], shape: &[usize]| Var::from_tensor(&Tensor::from_slice(v, shape, &dev)?);
    let params = Params {
        weights: weights
            .layers
            .iter()
            .map(|l| var(&l.weight, &[l.rows, l.cols]))
            .collect::<candle_core::Result<_>>()?,
        biases: weights
            .layers
            .iter()
            .map(|l| var(&l.bias, &[l.rows]))
            .collect::<candle_core::Result<_>>()?,
        eps_raw: var(&weights.eps_raw, &[dim])?,
    };
    let k = weights.quadrature_nodes;
    let (t, w) = gauss_legendre_unit(std::num::NonZeroUsize::new(k).expect("nodes"));
    let graph = Graph {
        nodes: Tensor::from_slice(&t, (1, k, 1), &dev)?,
        node_weights: Tensor::from_slice(&w, (1, k, 1), &dev)?,
        eps_floor: weights.eps_floor,
        k,
    };
    let all = Tensor::from_slice(batch, (rows, cols), &dev)?;
    let x = all.narrow(1, 0, dim)?.contiguous()?;
    let v = all.narrow(1, dim, dim)?;
    let err = (graph.forward(&params, &x)? - v)?.sqr()?.sum(1)?;
    let mut losses = Vec::new();
    let mut total = err.zeros_like()?.sum_all()?;
    for (g, &c) in cotangent.iter().enumerate() {
        let members = batch
            .chunks_exact(cols)
            .filter(|r| r[2 * dim] == g as f64)
            .count()
            .max(1);
        let mask: Vec<f64> = batch
            .chunks_exact(cols)
            .map(|r| {
                if r[2 * dim] == g as f64 {
                    1.0 / members as f64
                } else {
                    0.0
                }
            })
            .collect();
        let lg = (&err * Tensor::from_vec(mask, rows, &dev)?)?.sum_all()?;
        losses.push(lg.to_scalar::<f64>()?);
        total = (total + lg.affine(c, 0.0)?)?;
    }
    let grads = total.backward()?;
    let get = |v: &Var| -> candle_core::Result<Vec<f64>> {
        grads
            .get(v.as_tensor())
            .ok_or_else(|| candle_core::Error::Msg("no gradient".into()))?
            .flatten_all()?
            .to_vec1()
    };
    let mut theta = Vec::new();
    for (w, b) in params.weights.iter().zip(&params.biases) {
        theta.extend(get(w)?);
        theta.extend(get(b)?);
    }
    Ok((losses, theta, get(&params.eps_raw)?))
}
