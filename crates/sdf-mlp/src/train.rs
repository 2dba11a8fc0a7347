//! Training with `candle` (CPU): the four losses of docs/method.md §2 on a forward pass that carries
//! the input gradient and Hessian along with the value (explicit tangent propagation, so no
//! double backward is needed).

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use fields::Vector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::MlpError;
use crate::model::{Activation, Dense, MlpWeights};

/// Training settings. Defaults: hourglass 128-64-32-32, softplus β = 100, the paper's loss
/// weights (10, 0.1, 0.01, 0.01; see decision 0007 for why the benchmarks set tension to 0), Adam at 1e-3 with a cosine decay to 1e-5, batches of 4096
/// of which half come from the near-surface band.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    /// Hidden widths.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// Epochs; one epoch is as many samples as the training set has.
    pub epochs: usize,
    /// Mini-batch size.
    pub batch_size: usize,
    /// Initial learning rate.
    pub learning_rate: f64,
    /// Final learning rate of the cosine schedule.
    pub final_learning_rate: f64,
    /// Clamp `δ` of the L1 loss: `|clamp(Γ, ±δ) − clamp(d, ±δ)|`.
    pub clamp: f64,
    /// Weights of `L_SDF`, `L_grad`, `L_eik`, `L_tension`.
    pub loss_weights: [f64; 4],
    /// Fraction of each batch drawn from the samples with `|d| < band`.
    pub near_fraction: f64,
    /// Half-width of the near-surface band.
    pub band: f64,
    /// Seed of initialisation and batch sampling.
    pub seed: u64,
    /// Precision of the training graph (`F32` for speed; `F64` for tests).
    pub dtype: DType,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            hidden: vec![128, 64, 32, 32],
            activation: Activation::Softplus { beta: 100.0 },
            epochs: 30,
            batch_size: 4096,
            learning_rate: 1e-3,
            final_learning_rate: 1e-5,
            clamp: 0.5,
            loss_weights: [10.0, 0.1, 0.01, 0.01],
            near_fraction: 0.5,
            band: 0.1,
            seed: 0,
            dtype: DType::F32,
        }
    }
}

/// What training reports.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainReport {
    /// Mean total loss per epoch.
    pub loss_history: Vec<f64>,
    /// Mean of each loss term over the last epoch (unweighted): SDF, grad, Eikonal, tension.
    pub final_components: [f64; 4],
    /// Optimiser steps taken.
    pub steps: usize,
}

struct Net {
    weights: Vec<Var>,
    biases: Vec<Var>,
    activation: Activation,
}

/// Value, gradient streams and (upper-triangular) Hessian streams of a batch.
pub(crate) struct Jet {
    pub(crate) value: Tensor,
    pub(crate) gradient: Vec<Tensor>,
    pub(crate) hessian: Vec<Tensor>,
}

fn softplus(y: &Tensor) -> candle_core::Result<Tensor> {
    y.relu()? + y.abs()?.neg()?.exp()?.affine(1.0, 1.0)?.log()?
}

impl Net {
    /// Trainable copies of `w`'s parameters in `dtype`.
    fn from_weights(w: &MlpWeights, dtype: DType, dev: &Device) -> candle_core::Result<Self> {
        let var = |v: &[f64], shape: &[usize]| {
            Var::from_tensor(&Tensor::from_slice(v, shape, dev)?.to_dtype(dtype)?)
        };
        Ok(Self {
            weights: w
                .layers
                .iter()
                .map(|l| var(&l.weight, &[l.rows, l.cols]))
                .collect::<candle_core::Result<_>>()?,
            biases: w
                .layers
                .iter()
                .map(|l| var(&l.bias, &[l.rows]))
                .collect::<candle_core::Result<_>>()?,
            activation: w.activation,
        })
    }

    /// Forward pass with tangents along the inputs `along` (all of them when `None`): every
    /// stream goes through each layer's weights in one matrix product (streams stacked along
    /// the batch axis).
    fn forward(
        &self,
        u: &Tensor,
        along: Option<&[usize]>,
        with_hessian: bool,
    ) -> candle_core::Result<Jet> {
        let (b, dim) = u.dims2()?;
        let all: Vec<usize> = (0..dim).collect();
        let along = along.unwrap_or(&all);
        let d = along.len();
        let eye = Tensor::eye(dim, u.dtype(), u.device())?;
        let mut value = u.clone();
        let mut grads: Vec<Tensor> = along
            .iter()
            .map(|&k| eye.narrow(0, k, 1)?.broadcast_as((b, dim))?.contiguous())
            .collect::<candle_core::Result<_>>()?;
        let pairs: Vec<(usize, usize)> = (0..d).flat_map(|k| (k..d).map(move |l| (k, l))).collect();
        let smooth = matches!(self.activation, Activation::Softplus { .. });
        let hess_on = with_hessian && smooth;
        let mut hess: Vec<Tensor> = if hess_on {
            pairs
                .iter()
                .map(|_| u.zeros_like())
                .collect::<candle_core::Result<_>>()?
        } else {
            Vec::new()
        };
        let last = self.weights.len() - 1;
        for (li, (w, bias)) in self.weights.iter().zip(&self.biases).enumerate() {
            let mut blocks = vec![value.clone()];
            blocks.extend(grads.iter().cloned());
            blocks.extend(hess.iter().cloned());
            let x = Tensor::cat(&blocks, 0)?;
            let z_all = x.matmul(&w.as_tensor().t()?)?;
            let z = z_all.narrow(0, 0, b)?.broadcast_add(bias.as_tensor())?;
            let tz: Vec<Tensor> = (0..d)
                .map(|k| z_all.narrow(0, (1 + k) * b, b))
                .collect::<candle_core::Result<_>>()?;
            let hz: Vec<Tensor> = (0..hess.len())
                .map(|p| z_all.narrow(0, (1 + d + p) * b, b))
                .collect::<candle_core::Result<_>>()?;
            if li == last {
                value = z;
                grads = tz;
                hess = hz;
                break;
            }
            match self.activation {
                Activation::Relu => {
                    let mask = z.gt(0.0)?.to_dtype(z.dtype())?;
                    value = z.relu()?;
                    grads = tz
                        .iter()
                        .map(|t| t * &mask)
                        .collect::<candle_core::Result<_>>()?;
                }
                Activation::Softplus { beta } => {
                    let y = z.affine(beta, 0.0)?;
                    let s1 = candle_nn::ops::sigmoid(&y)?;
                    value = softplus(&y)?.affine(1.0 / beta, 0.0)?;
                    if hess_on {
                        let s2 = ((&s1 * s1.affine(-1.0, 1.0)?)?).affine(beta, 0.0)?;
                        hess = pairs
                            .iter()
                            .zip(&hz)
                            .map(|(&(k, l), h)| (&s2 * &tz[k] * &tz[l])? + (&s1 * h)?)
                            .collect::<candle_core::Result<_>>()?;
                    }
                    grads = tz
                        .iter()
                        .map(|t| t * &s1)
                        .collect::<candle_core::Result<_>>()?;
                }
            }
        }
        Ok(Jet {
            value,
            gradient: grads,
            hessian: hess,
        })
    }
}

/// The four loss terms (unweighted means) of a batch.
fn losses(
    jet: &Jet,
    target: &Tensor,
    target_grad: &Tensor,
    clamp: f64,
) -> candle_core::Result<[Tensor; 4]> {
    let c = |t: &Tensor| t.clamp(-clamp, clamp);
    let l_sdf = (c(&jet.value)? - c(target)?)?.abs()?.mean_all()?;
    let g = Tensor::cat(&jet.gradient, 1)?; // (B, D)
    let norm = g.sqr()?.sum_keepdim(1)?.sqrt()?;
    let tnorm = target_grad.sqr()?.sum_keepdim(1)?.sqrt()?;
    let dot = (&g * target_grad)?.sum_keepdim(1)?;
    let cos = (dot / ((&norm * &tnorm)?.affine(1.0, 1e-9))?)?;
    let l_grad = cos.affine(-1.0, 1.0)?.mean_all()?;
    let l_eik = norm.affine(1.0, -1.0)?.abs()?.mean_all()?;
    let d = jet.gradient.len();
    let l_tension = if jet.hessian.is_empty() {
        l_sdf.zeros_like()?
    } else {
        // ‖∇²Γ‖²_F: diagonal terms once, off-diagonal twice.
        let mut idx = 0;
        let mut acc: Option<Tensor> = None;
        for k in 0..d {
            for l in k..d {
                let w = if k == l { 1.0 } else { 2.0 };
                let term = jet.hessian[idx].sqr()?.affine(w, 0.0)?;
                acc = Some(match acc {
                    None => term,
                    Some(a) => (a + term)?,
                });
                idx += 1;
            }
        }
        acc.map_or_else(|| l_sdf.zeros_like(), |a| a.mean_all())?
    };
    Ok([l_sdf, l_grad, l_eik, l_tension])
}

fn check_config(config: &TrainConfig) -> Result<(), MlpError> {
    let bad = |m: String| Err(MlpError::InvalidConfig(m));
    if config.hidden.is_empty() {
        return bad("at least one hidden layer is needed".into());
    }
    if config.epochs == 0 || config.batch_size == 0 {
        return bad("epochs and batch size must be positive".into());
    }
    let positive = [
        ("learning_rate", config.learning_rate),
        ("final_learning_rate", config.final_learning_rate),
        ("clamp", config.clamp),
        ("band", config.band),
    ];
    for (name, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return bad(format!("{name} must be finite and positive, got {v}"));
        }
    }
    if config
        .loss_weights
        .iter()
        .any(|w| !(w.is_finite() && *w >= 0.0))
    {
        return bad("loss weights must be finite and ≥ 0".into());
    }
    if !(0.0..=1.0).contains(&config.near_fraction) {
        return bad(format!(
            "near_fraction must be in [0, 1], got {}",
            config.near_fraction
        ));
    }
    if !matches!(config.dtype, DType::F32 | DType::F64) {
        return bad("dtype must be F32 or F64".into());
    }
    Ok(())
}

/// Trains a network SDF on labelled samples (points, distances, unit gradients), in the
/// samples' own coordinates with offset `offset` and scale `scale` (see [`MlpWeights`]).
///
/// `progress(epoch, mean loss)` is called after every epoch.
pub fn train<const D: usize>(
    points: &[Vector<D>],
    values: &[f64],
    gradients: &[Vector<D>],
    offset: Vector<D>,
    scale: f64,
    config: &TrainConfig,
    progress: impl FnMut(usize, f64),
) -> Result<(MlpWeights, TrainReport), MlpError> {
    let along: Vec<usize> = (0..D).collect();
    let flat: Vec<f64> = gradients.iter().flat_map(|g| g.iter().copied()).collect();
    train_along(
        points, values, &flat, &along, offset, scale, config, progress,
    )
}

/// [`train`] for a field that is a distance along some of its inputs only: the gradient,
/// Eikonal and tension losses are taken over the inputs `along` (distinct, below `D`), and
/// `gradients` holds, per sample, the target's derivatives along them (`along.len()` values
/// each, in `along`'s order). The configuration-space distance field is one: a distance in
/// the joints, not in the point it is asked about.
#[allow(clippy::too_many_arguments)]
pub fn train_along<const D: usize>(
    points: &[Vector<D>],
    values: &[f64],
    gradients: &[f64],
    along: &[usize],
    offset: Vector<D>,
    scale: f64,
    config: &TrainConfig,
    mut progress: impl FnMut(usize, f64),
) -> Result<(MlpWeights, TrainReport), MlpError> {
    let t = along.len();
    let distinct = along
        .iter()
        .enumerate()
        .all(|(i, &k)| k < D && !along[..i].contains(&k));
    if t == 0 || !distinct {
        return Err(MlpError::InvalidConfig(format!(
            "the derivative inputs {along:?} must be distinct, non-empty and below {D}"
        )));
    }
    check_config(config)?;
    let n = points.len();
    if n == 0 || values.len() != n || gradients.len() != n * t {
        return Err(MlpError::InvalidData(format!(
            "{n} points, {} values, {} gradient entries (need equal, non-zero counts, {t} entries a point)",
            values.len(),
            gradients.len()
        )));
    }
    let finite = points.iter().all(|p| p.iter().all(|v| v.is_finite()))
        && gradients.iter().all(|v| v.is_finite())
        && values.iter().all(|v| v.is_finite());
    if !finite {
        return Err(MlpError::InvalidData("a sample is not finite".into()));
    }
    let init = MlpWeights::initial(
        D,
        &config.hidden,
        config.activation,
        offset.iter().copied().collect(),
        scale,
        config.seed,
    )?;
    let dev = Device::Cpu;
    let dtype = config.dtype;
    let tensor = |v: &[f64], shape: &[usize]| -> candle_core::Result<Tensor> {
        Tensor::from_slice(v, shape, &dev)?.to_dtype(dtype)
    };
    let net = Net::from_weights(&init, dtype, &dev)?;
    let mut vars = net.weights.clone();
    vars.extend(net.biases.iter().cloned());
    let mut opt = AdamW::new(
        vars,
        ParamsAdamW {
            lr: config.learning_rate,
            weight_decay: 0.0,
            ..ParamsAdamW::default()
        },
    )?;
    let near: Vec<usize> = (0..n)
        .filter(|&i| values[i].abs() < config.band * scale)
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed.wrapping_add(0x5df));
    let steps_per_epoch = n.div_ceil(config.batch_size);
    let total_steps = steps_per_epoch * config.epochs;
    let batch = config.batch_size.min(n);
    let n_near = if near.is_empty() {
        0
    } else {
        (config.near_fraction * batch as f64).round() as usize
    };
    let mut report = TrainReport {
        loss_history: Vec::with_capacity(config.epochs),
        final_components: [0.0; 4],
        steps: 0,
    };
    let (mut ub, mut db, mut gb) = (Vec::new(), Vec::new(), Vec::new());
    let w = config.loss_weights;
    for epoch in 0..config.epochs {
        let (mut sum, mut parts) = (0.0, [0.0; 4]);
        for step in 0..steps_per_epoch {
            let progress_frac = report.steps as f64 / total_steps.max(1) as f64;
            let lr = config.final_learning_rate
                + 0.5
                    * (config.learning_rate - config.final_learning_rate)
                    * (1.0 + (std::f64::consts::PI * progress_frac).cos());
            opt.set_learning_rate(lr);
            ub.clear();
            db.clear();
            gb.clear();
            for j in 0..batch {
                let i = if j < n_near {
                    near[rng.random_range(0..near.len())]
                } else {
                    rng.random_range(0..n)
                };
                ub.extend(points[i].iter().zip(&offset).map(|(x, c)| (x - c) / scale));
                db.push(values[i] / scale);
                gb.extend_from_slice(&gradients[i * t..(i + 1) * t]);
            }
            let u = tensor(&ub, &[batch, D])?;
            let d = tensor(&db, &[batch, 1])?;
            let g = tensor(&gb, &[batch, t])?;
            let jet = net.forward(&u, Some(along), w[3] > 0.0)?;
            let terms = losses(&jet, &d, &g, config.clamp / scale)?;
            let mut total = terms[0].affine(w[0], 0.0)?;
            for (t, wk) in terms.iter().zip(w).skip(1) {
                total = (total + t.affine(wk, 0.0)?)?;
            }
            let value = total.to_dtype(DType::F64)?.to_scalar::<f64>()?;
            if !value.is_finite() {
                return Err(MlpError::NonFiniteLoss { epoch, step });
            }
            opt.backward_step(&total)?;
            report.steps += 1;
            sum += value / steps_per_epoch as f64;
            for (p, t) in parts.iter_mut().zip(&terms) {
                *p += t.to_dtype(DType::F64)?.to_scalar::<f64>()? / steps_per_epoch as f64;
            }
        }
        report.loss_history.push(sum);
        report.final_components = parts;
        progress(epoch, sum);
    }
    let export = |v: &Var| -> candle_core::Result<Vec<f64>> {
        v.as_tensor()
            .to_dtype(DType::F64)?
            .flatten_all()?
            .to_vec1::<f64>()
    };
    let layers = init
        .layers
        .iter()
        .zip(net.weights.iter().zip(&net.biases))
        .map(|(l, (wt, b))| {
            Ok(Dense {
                rows: l.rows,
                cols: l.cols,
                weight: export(wt)?,
                bias: export(b)?,
            })
        })
        .collect::<candle_core::Result<Vec<_>>>()?;
    let weights = MlpWeights { layers, ..init };
    weights.validate()?;
    Ok((weights, report))
}

/// Value, gradient (`D` entries) and upper-triangular Hessian (`k ≤ l`, row by row) at a point.
pub type PointJet = (f64, Vec<f64>, Vec<f64>);

/// The training graph's forward pass (value, gradient, Hessian streams) of `weights` at
/// physical points, in f64: the reference the fast path is tested against.
pub fn reference_jets<const D: usize>(
    weights: &MlpWeights,
    points: &[Vector<D>],
) -> Result<Vec<PointJet>, MlpError> {
    reference_jets_along(weights, points, None)
}

/// [`reference_jets`] with the derivatives along the inputs `along` only (all when `None`):
/// gradient in `along`'s order, Hessian upper-triangular over them.
pub fn reference_jets_along<const D: usize>(
    weights: &MlpWeights,
    points: &[Vector<D>],
    along: Option<&[usize]>,
) -> Result<Vec<PointJet>, MlpError> {
    weights.validate()?;
    let dev = Device::Cpu;
    let net = Net::from_weights(weights, DType::F64, &dev)?;
    let s = weights.scale;
    let flat: Vec<f64> = points
        .iter()
        .flat_map(|p| (0..D).map(move |k| (p[k] - weights.offset[k]) / s))
        .collect();
    let u = Tensor::from_slice(&flat, (points.len(), D), &dev)?;
    let jet = net.forward(&u, along, true)?;
    let col = |t: &Tensor| -> candle_core::Result<Vec<f64>> { t.flatten_all()?.to_vec1::<f64>() };
    let value = col(&jet.value)?;
    let grads: Vec<Vec<f64>> = jet
        .gradient
        .iter()
        .map(col)
        .collect::<candle_core::Result<_>>()?;
    let hess: Vec<Vec<f64>> = jet
        .hessian
        .iter()
        .map(col)
        .collect::<candle_core::Result<_>>()?;
    Ok((0..points.len())
        .map(|i| {
            (
                s * value[i],
                grads.iter().map(|g| g[i]).collect(),
                hess.iter().map(|h| h[i] / s).collect(),
            )
        })
        .collect())
}
