//! Training with `candle` (CPU): the pulled-back velocity `J_Φ⁻¹ g(Φ)` of a whole batch by one
//! forward pass through the layers and one tangent pass back through their closed-form
//! inverses (no linear solve), a smooth-L1 velocity loss in normalised units, a time-free path
//! loss (each demonstration's latent image on the ray of its start), Adam with cosine decay,
//! full batches (deterministic on any thread count).

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use fields::Trajectory;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal, Uniform};

use crate::error::FlowSkillError;
use crate::model::{CouplingLayer, FlowWeights, LatentField, MAX_HIDDEN, Normalisation};

/// Changes whenever the trainer's arithmetic changes (its settings are in [`TrainConfig`]):
/// caches of trained models include it in their key. 2: the path loss relative to each
/// sample's own latent radius; the slow start out of the velocity loss. 3: the final braking
/// out of it too. 4: the braking latent field (cruise speed and braking radius learned). 5: the
/// state-space path loss.
pub const TRAINER_REVISION: u32 = 5;

/// The path loss divides by `‖y‖² + PATH_SOFTENING ‖y₀‖²`.
const PATH_SOFTENING: f64 = 1e-2;

/// The shape of the map and its initialisation.
#[derive(Debug, Clone, PartialEq)]
pub struct Architecture {
    /// Number of coupling layers.
    pub layers: usize,
    /// Hidden units of each layer's conditioner.
    pub hidden: usize,
    /// Bound of the log-scales.
    pub s_max: f64,
    /// Standard deviation of the conditioners' first-layer weights at initialisation (the
    /// inverse length scale of their features, in normalised units).
    pub feature_scale: f64,
    /// Standard deviation of the scale and shift heads at initialisation (0: `φ` starts as
    /// the identity).
    pub head_std: f64,
}

impl Default for Architecture {
    fn default() -> Self {
        Self {
            layers: 10,
            hidden: 48,
            s_max: 1.0,
            feature_scale: 2.0,
            head_std: 0.0,
        }
    }
}

/// Training settings (the choices are in docs/decisions/0018-flow-skill.md).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    /// The map.
    pub arch: Architecture,
    /// Optimiser steps (full batches).
    pub steps: usize,
    /// Initial learning rate.
    pub learning_rate: f64,
    /// Learning rate at the last step (cosine decay in between).
    pub final_learning_rate: f64,
    /// Samples taken from each demonstration, evenly by index.
    pub samples_per_demo: usize,
    /// Transition of the smooth-L1 velocity loss (normalised velocity units).
    pub huber_delta: f64,
    /// Weight of the path loss.
    pub path_weight: f64,
    /// Samples of a demonstration before its speed first reaches this fraction of its peak
    /// speed, and after it last does, are left out of the velocity loss (they stay in the path
    /// loss): the latent field cannot start at rest, and its speed near the goal is fixed by
    /// the rate; matching the slow start and the final braking distorts the map.
    pub slow_fraction: f64,
    /// The latent rate `λ` (per normalised time unit) at initialisation.
    pub initial_rate: f64,
    /// Whether `λ` is learned (else it stays at `initial_rate`, the claimed rate).
    pub learn_rate: bool,
    /// The latent cruise speed `v₀` at initialisation (learned; 0 keeps the linear field).
    pub initial_speed: f64,
    /// The latent braking radius `r_c` at initialisation (learned).
    pub initial_core: f64,
    /// Weight of the time-to-goal loss (0: off): each sample's latent radius against the
    /// cruise speed times its demonstration's remaining time, relative to the squared mean of
    /// those targets (decision 0018).
    pub time_weight: f64,
    /// Weight of the state-space path loss (0: off; default 10): each sample against the point of its
    /// demonstration's reproduced path that the latent ray maps back to, `Φ⁻¹` of the sample's
    /// latent state projected onto the ray of its start, in squared normalised units
    /// (decision 0018).
    pub state_path_weight: f64,
    /// Seed of the masks and the initial weights.
    pub seed: u64,
    /// Train in f64 instead of f32.
    pub double_precision: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            arch: Architecture::default(),
            steps: 1500,
            learning_rate: 3e-3,
            final_learning_rate: 1e-4,
            samples_per_demo: 200,
            huber_delta: 1.0,
            path_weight: 1.0,
            slow_fraction: 0.2,
            initial_rate: 1.0,
            learn_rate: false,
            initial_speed: 1.5,
            initial_core: 0.1,
            time_weight: 0.0,
            state_path_weight: 10.0,
            seed: 0,
            double_precision: false,
        }
    }
}

/// What training did.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainReport {
    /// Total loss at every step.
    pub loss_history: Vec<f64>,
    /// Last step's velocity, path and state-space path losses (0 where off).
    pub final_components: [f64; 3],
    /// Training samples.
    pub samples: usize,
}

/// Training samples in normalised units.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSet {
    /// State dimension.
    pub dim: usize,
    /// The normalisation: goal the mean final state, scale the largest coordinate offset
    /// from it, time scale the mean demonstration duration.
    pub normalisation: Normalisation,
    /// Sample states (flat, normalised).
    pub states: Vec<f64>,
    /// Velocities there by central differences of the raw samples (flat, normalised).
    pub velocities: Vec<f64>,
    /// Whether each sample is in the velocity loss (1) or not (0).
    pub in_velocity_loss: Vec<f64>,
    /// The demonstration's remaining (normalised) time at each sample.
    pub remaining: Vec<f64>,
    /// The demonstration of each sample.
    pub demo: Vec<u32>,
    /// Index (into the samples) of each demonstration's first sample.
    pub starts: Vec<u32>,
}

impl TrainingSet {
    /// `per_demo` samples from each demonstration (all of one dimension ≥ 2, at least 3
    /// samples each).
    pub fn new(
        demos: &[Trajectory],
        per_demo: usize,
        slow_fraction: f64,
    ) -> Result<Self, FlowSkillError> {
        let bad = |m: String| Err(FlowSkillError::InvalidData(m));
        let Some(first) = demos.first() else {
            return bad("no demonstrations".into());
        };
        let dim = first.dim();
        if dim < 2 {
            return bad(format!("dimension {dim}: a coupling flow needs at least 2"));
        }
        if per_demo < 2 {
            return bad(format!(
                "{per_demo} samples per demonstration: need at least 2"
            ));
        }
        for (i, d) in demos.iter().enumerate() {
            if d.dim() != dim {
                return bad(format!(
                    "demonstration {i} has dimension {}, not {dim}",
                    d.dim()
                ));
            }
            if d.len() < 3 {
                return bad(format!("demonstration {i} has fewer than 3 samples"));
            }
        }
        let Some((goal, scale)) = fields::goal_and_scale(demos) else {
            return bad("the demonstrations do not move".into());
        };
        let time_scale = demos.iter().map(|d| d.duration()).sum::<f64>() / demos.len() as f64;
        let mut set = Self {
            dim,
            normalisation: Normalisation {
                goal: goal.clone(),
                scale,
                time_scale,
            },
            states: Vec::new(),
            velocities: Vec::new(),
            in_velocity_loss: Vec::new(),
            remaining: Vec::new(),
            demo: Vec::new(),
            starts: Vec::new(),
        };
        for (k, d) in demos.iter().enumerate() {
            let n = d.len();
            let m = per_demo.min(n);
            set.starts.push(set.demo.len() as u32);
            let mut speeds = Vec::with_capacity(m);
            for s in 0..m {
                let i = (s * (n - 1) + (m - 1) / 2) / (m - 1);
                let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
                let dt = (d.times()[b] - d.times()[a]) / time_scale;
                let (xa, xb, xi) = (d.states().get(a), d.states().get(b), d.states().get(i));
                let mut speed2 = 0.0;
                for c in 0..dim {
                    let v = (xb[c] - xa[c]) / scale / dt;
                    set.states.push((xi[c] - goal[c]) / scale);
                    set.velocities.push(v);
                    speed2 += v * v;
                }
                speeds.push(speed2.sqrt());
                set.remaining
                    .push((d.times()[n - 1] - d.times()[i]) / time_scale);
                set.demo.push(k as u32);
            }
            let peak = speeds.iter().copied().fold(0.0, f64::max);
            let fast = |v: &f64| *v >= slow_fraction * peak;
            let first = speeds.iter().position(fast).unwrap_or(0);
            let last = speeds.iter().rposition(fast).unwrap_or(m - 1);
            set.in_velocity_loss.extend((0..m).map(|s| {
                if (first..=last).contains(&s) {
                    1.0
                } else {
                    0.0
                }
            }));
        }
        Ok(set)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.demo.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.demo.is_empty()
    }
}

/// Seeded masks: pairs of complementary layers over a random half split of the coordinates.
fn masks(dim: usize, layers: usize, rng: &mut ChaCha8Rng) -> Vec<(Vec<usize>, Vec<usize>)> {
    let mut out = Vec::with_capacity(layers);
    let mut perm: Vec<usize> = (0..dim).collect();
    for l in 0..layers {
        if l % 2 == 0 {
            perm.shuffle(rng);
        }
        let (mut a, mut b) = (perm[..dim / 2].to_vec(), perm[dim / 2..].to_vec());
        if l % 2 == 1 {
            std::mem::swap(&mut a, &mut b);
        }
        a.sort_unstable();
        b.sort_unstable();
        out.push((a, b));
    }
    out
}

impl FlowWeights {
    /// Seeded initial weights: masks, features `W₁ ~ N(0, feature_scale²)`,
    /// `b₁ ~ U(−feature_scale, feature_scale)`, heads `~ N(0, head_std²)` (zero biases).
    pub fn initial(
        dim: usize,
        arch: &Architecture,
        latent: LatentField,
        normalisation: Normalisation,
        seed: u64,
    ) -> Result<Self, FlowSkillError> {
        if arch.hidden == 0 || arch.hidden > MAX_HIDDEN || arch.layers == 0 {
            return Err(FlowSkillError::InvalidConfig(format!(
                "need 1..={MAX_HIDDEN} hidden units and at least one layer, got {} and {}",
                arch.hidden, arch.layers
            )));
        }
        if !(arch.feature_scale.is_finite()
            && arch.feature_scale > 0.0
            && arch.head_std.is_finite()
            && arch.head_std >= 0.0)
        {
            return Err(FlowSkillError::InvalidConfig(format!(
                "feature_scale {} must be positive and head_std {} non-negative",
                arch.feature_scale, arch.head_std
            )));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let h = arch.hidden;
        let normal = |n: usize, std: f64, rng: &mut ChaCha8Rng| -> Vec<f64> {
            (0..n)
                .map(|_| std * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng))
                .collect()
        };
        let uniform = Uniform::new_inclusive(-arch.feature_scale, arch.feature_scale)
            .map_err(|e| FlowSkillError::InvalidConfig(e.to_string()))?;
        let mut layers = Vec::with_capacity(arch.layers);
        for (fixed, moved) in masks(dim, arch.layers, &mut rng) {
            let (a, b) = (fixed.len(), moved.len());
            let w1 = normal(h * a, arch.feature_scale, &mut rng);
            let b1 = (0..h).map(|_| uniform.sample(&mut rng)).collect();
            let ws = normal(b * h, arch.head_std, &mut rng);
            let wt = normal(b * h, arch.head_std, &mut rng);
            layers.push(CouplingLayer {
                fixed,
                moved,
                w1,
                b1,
                ws,
                bs: vec![0.0; b],
                wt,
                bt: vec![0.0; b],
            });
        }
        let w = Self {
            dim,
            hidden: h,
            s_max: arch.s_max,
            layers,
            rate: latent.rate,
            speed: latent.speed,
            core: latent.core,
            normalisation,
        };
        w.validate()?;
        Ok(w)
    }
}

struct LayerVars {
    fixed: Vec<usize>,
    moved: Vec<usize>,
    w1: Var,
    b1: Var,
    ws: Var,
    bs: Var,
    wt: Var,
    bt: Var,
}

/// What the tangent pass needs of one layer's forward pass.
struct Saved {
    zb: Tensor,
    h: Tensor,
    th: Tensor,
    e: Tensor,
}

struct Model {
    layers: Vec<LayerVars>,
    log_rate: Var,
    /// `v₀` is kept as `v₀ = exp(log_speed)` when positive; a zero speed stays zero.
    log_speed: Option<Var>,
    log_core: Var,
    s_max: f64,
}

fn cat_cols(cols: &[Tensor], idx: &[usize]) -> candle_core::Result<Tensor> {
    let parts: Vec<&Tensor> = idx.iter().map(|&i| &cols[i]).collect();
    Tensor::cat(&parts, 1)
}

impl Model {
    /// Trainable variables holding `w`.
    fn new(w: &FlowWeights, dtype: DType, dev: &Device) -> candle_core::Result<Self> {
        let var = |v: &[f64], shape: &[usize]| -> candle_core::Result<Var> {
            Var::from_tensor(&Tensor::from_slice(v, shape, dev)?.to_dtype(dtype)?)
        };
        let h = w.hidden;
        let mut layers = Vec::with_capacity(w.layers.len());
        for l in &w.layers {
            let (a, b) = (l.fixed.len(), l.moved.len());
            layers.push(LayerVars {
                fixed: l.fixed.clone(),
                moved: l.moved.clone(),
                w1: var(&l.w1, &[h, a])?,
                b1: var(&l.b1, &[h])?,
                ws: var(&l.ws, &[b, h])?,
                bs: var(&l.bs, &[b])?,
                wt: var(&l.wt, &[b, h])?,
                bt: var(&l.bt, &[b])?,
            });
        }
        Ok(Self {
            layers,
            log_rate: var(&[w.rate.ln()], &[1])?,
            log_speed: if w.speed > 0.0 {
                Some(var(&[w.speed.ln()], &[1])?)
            } else {
                None
            },
            log_core: var(&[w.core.ln()], &[1])?,
            s_max: w.s_max,
        })
    }

    /// The normalised velocity `J_Φ⁻¹ g(Φ(x) − Φ(0))` of a batch `x` `(N, D)`, as training
    /// computes it.
    fn velocity(&self, x: &Tensor) -> candle_core::Result<(Tensor, Tensor, Tensor)> {
        let (_, dim) = x.dims2()?;
        let cols: Vec<Tensor> = (0..dim)
            .map(|c| x.narrow(1, c, 1))
            .collect::<candle_core::Result<_>>()?;
        let zero: Vec<Tensor> = (0..dim)
            .map(|_| Tensor::zeros((1, 1), x.dtype(), x.device()))
            .collect::<candle_core::Result<_>>()?;
        let (z, saved) = self.forward(cols, true)?;
        let (origin, _) = self.forward(zero, false)?;
        let origin = Tensor::cat(&origin, 1)?;
        let y = Tensor::cat(&z, 1)?.broadcast_sub(&origin)?;
        // g = −(v₀ / (‖y‖ + r_c) + λ) y.
        let mut k = self
            .log_rate
            .as_tensor()
            .exp()?
            .broadcast_as((y.dim(0)?, 1))?
            .contiguous()?;
        if let Some(log_speed) = &self.log_speed {
            let r = (y.sqr()?.sum_keepdim(1)? + 1e-30)?.sqrt()?;
            let rc = r.broadcast_add(&self.log_core.as_tensor().exp()?)?;
            k = (k + rc.recip()?.broadcast_mul(&log_speed.as_tensor().exp()?)?)?;
        }
        let g = y.broadcast_mul(&k)?.neg()?;
        let g_cols: Vec<Tensor> = (0..dim)
            .map(|c| g.narrow(1, c, 1))
            .collect::<candle_core::Result<_>>()?;
        Ok((
            Tensor::cat(&self.inverse_tangent(g_cols, &saved)?, 1)?,
            y,
            origin,
        ))
    }

    /// `Φ⁻¹` of a batch `(N, D)`: each layer's closed-form inverse, last layer first.
    fn inverse(&self, z: &Tensor) -> candle_core::Result<Tensor> {
        let dim = z.dim(1)?;
        let mut z: Vec<Tensor> = (0..dim)
            .map(|c| z.narrow(1, c, 1))
            .collect::<candle_core::Result<_>>()?;
        for l in self.layers.iter().rev() {
            let za = cat_cols(&z, &l.fixed)?;
            let zb = cat_cols(&z, &l.moved)?;
            let [_, _, e, t] = self.conditioner(l, &za)?;
            let back = ((zb - t)? / e)?;
            for (j, &b) in l.moved.iter().enumerate() {
                z[b] = back.narrow(1, j, 1)?;
            }
        }
        Tensor::cat(&z, 1)
    }

    /// A layer's conditioner at its fixed coordinates `za`: the hidden units `h`, the
    /// squashed log-scales `th`, the scales `e = exp(s_max th)` and the shifts `t`.
    fn conditioner(&self, l: &LayerVars, za: &Tensor) -> candle_core::Result<[Tensor; 4]> {
        let h = za
            .matmul(&l.w1.as_tensor().t()?)?
            .broadcast_add(l.b1.as_tensor())?
            .tanh()?;
        let th = h
            .matmul(&l.ws.as_tensor().t()?)?
            .broadcast_add(l.bs.as_tensor())?
            .tanh()?;
        let e = (&th * self.s_max)?.exp()?;
        let t = h
            .matmul(&l.wt.as_tensor().t()?)?
            .broadcast_add(l.bt.as_tensor())?;
        Ok([h, th, e, t])
    }

    /// `Φ` of a batch given as columns `(N, 1)`, with what the tangent pass needs.
    fn forward(
        &self,
        mut z: Vec<Tensor>,
        save: bool,
    ) -> candle_core::Result<(Vec<Tensor>, Vec<Saved>)> {
        let mut saved = Vec::new();
        for l in &self.layers {
            let za = cat_cols(&z, &l.fixed)?;
            let zb = cat_cols(&z, &l.moved)?;
            let [h, th, e, t] = self.conditioner(l, &za)?;
            let out = ((&zb * &e)? + t)?;
            for (j, &b) in l.moved.iter().enumerate() {
                z[b] = out.narrow(1, j, 1)?;
            }
            if save {
                saved.push(Saved { zb, h, th, e });
            }
        }
        Ok((z, saved))
    }

    /// `J_Φ⁻¹ w` given the forward pass's saved values: the tangent of each layer's inverse.
    fn inverse_tangent(
        &self,
        mut w: Vec<Tensor>,
        saved: &[Saved],
    ) -> candle_core::Result<Vec<Tensor>> {
        for (l, s) in self.layers.iter().zip(saved).rev() {
            let wa = cat_cols(&w, &l.fixed)?;
            let wb = cat_cols(&w, &l.moved)?;
            let hd = (wa.matmul(&l.w1.as_tensor().t()?)? * (1.0 - s.h.sqr()?)?)?;
            let sd = ((hd.matmul(&l.ws.as_tensor().t()?)? * (1.0 - s.th.sqr()?)?)? * self.s_max)?;
            let td = hd.matmul(&l.wt.as_tensor().t()?)?;
            let back = ((((wb - (&s.zb * &s.e)?.mul(&sd)?)? - td)?) / &s.e)?;
            for (j, &b) in l.moved.iter().enumerate() {
                w[b] = back.narrow(1, j, 1)?;
            }
        }
        Ok(w)
    }
}

/// The smooth-L1 loss of the residuals `r` `(N, D)`, averaged over the rows with `mask` 1
/// (`mask` `(N, 1)`, `count` of them) and the coordinates.
fn huber(r: &Tensor, delta: f64, mask: &Tensor, count: f64) -> candle_core::Result<Tensor> {
    let d = r.abs()?;
    let m = d.clamp(0.0, delta)?;
    let per = ((m.sqr()? * (0.5 / delta))? + (d - m)?)?.broadcast_mul(mask)?;
    per.sum_all()? / (count * r.dim(1)? as f64)
}

/// Trains a flow skill on demonstrations. `progress` gets `(step, loss)` after every step.
/// Deterministic for a given config and data, on any number of threads.
pub fn train(
    demos: &[Trajectory],
    config: &TrainConfig,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<(FlowWeights, TrainReport), FlowSkillError> {
    let bad = |m: String| Err(FlowSkillError::InvalidConfig(m));
    if config.steps == 0 {
        return bad("steps must be positive".into());
    }
    if !(config.learning_rate > 0.0
        && config.final_learning_rate > 0.0
        && config.huber_delta > 0.0
        && config.path_weight >= 0.0
        && config.time_weight >= 0.0
        && config.state_path_weight >= 0.0
        && config.initial_rate > 0.0
        && config.initial_speed >= 0.0
        && config.initial_core > 0.0
        && config.arch.s_max > 0.0)
    {
        return bad(
            "learning rates, huber_delta, initial_rate and s_max must be positive; the loss weights non-negative"
                .into(),
        );
    }
    if !(0.0..1.0).contains(&config.slow_fraction) {
        return bad(format!(
            "slow_fraction {} must be in [0, 1)",
            config.slow_fraction
        ));
    }
    let data = TrainingSet::new(demos, config.samples_per_demo, config.slow_fraction)?;
    let dim = data.dim;
    let init = FlowWeights::initial(
        dim,
        &config.arch,
        LatentField {
            rate: config.initial_rate,
            speed: config.initial_speed,
            core: config.initial_core,
        },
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
    let model = Model::new(&init, dtype, &dev)?;
    let mut params: Vec<Var> = Vec::new();
    for l in &model.layers {
        params.extend([&l.w1, &l.b1, &l.ws, &l.bs, &l.wt, &l.bt].map(|v| (*v).clone()));
    }
    if config.learn_rate {
        params.push(model.log_rate.clone());
    }
    if let Some(v) = &model.log_speed {
        params.push(v.clone());
        params.push(model.log_core.clone());
    }
    let n = data.len();
    let x = tensor(&data.states, &[n, dim])?;
    let v = tensor(&data.velocities, &[n, dim])?;
    let mask = tensor(&data.in_velocity_loss, &[n, 1])?;
    let remaining = tensor(&data.remaining, &[n, 1])?;
    let count = data.in_velocity_loss.iter().sum::<f64>().max(1.0);
    let demo_idx = Tensor::from_slice(&data.demo, n, &dev)?;
    let start_idx = Tensor::from_slice(&data.starts, data.starts.len(), &dev)?;
    let mut opt = AdamW::new(
        params,
        ParamsAdamW {
            lr: config.learning_rate,
            weight_decay: 0.0,
            ..ParamsAdamW::default()
        },
    )?;
    let mut history = Vec::with_capacity(config.steps);
    let mut components = [0.0; 3];
    for step in 0..config.steps {
        let progress_frac = step as f64 / (config.steps.max(2) - 1) as f64;
        let lr = config.final_learning_rate
            + 0.5
                * (config.learning_rate - config.final_learning_rate)
                * (1.0 + (std::f64::consts::PI * progress_frac).cos());
        opt.set_learning_rate(lr);
        let (f, y, origin) = model.velocity(&x)?;
        let vel_loss = huber(&(f - &v)?, config.huber_delta, &mask, count)?;
        let mut total = vel_loss.clone();
        if config.path_weight > 0.0 || config.state_path_weight > 0.0 {
            // Each sample's latent state against the ray from the origin through its
            // demonstration's start: the squared distance to the ray (the part across it,
            // and the part behind the origin) relative to the sample's own squared radius
            // (the squared sine of its angle off the ray, so that the final approach, where
            // the radii are small, counts as much as the start), softened by a hundredth of
            // the start's squared radius at the goal itself.
            let y0 = y.index_select(&start_idx, 0)?;
            let r0 = y0.sqr()?.sum_keepdim(1)?;
            let u = y0.broadcast_div(&r0.sqrt()?)?;
            let (u, r0) = (
                u.index_select(&demo_idx, 0)?,
                r0.index_select(&demo_idx, 0)?,
            );
            let along = (&y * &u)?.sum_keepdim(1)?;
            if config.path_weight > 0.0 {
                let across = (&y - u.broadcast_mul(&along)?)?.sqr()?.sum_keepdim(1)?;
                let behind = along.neg()?.relu()?.sqr()?;
                let radius = (y.sqr()?.sum_keepdim(1)? + (&r0 * PATH_SOFTENING)?)?;
                let path_loss = ((across + behind)? / radius)?.mean_all()?;
                components[1] = path_loss.to_dtype(DType::F64)?.to_scalar::<f64>()?;
                total = (total + (path_loss * config.path_weight)?)?;
            }
            if config.state_path_weight > 0.0 {
                // The reproduction from a demonstration's start runs along Φ⁻¹ of the
                // segment from its latent start to the goal: the sample against the point
                // of that segment its latent state projects to (clamped to the segment, so
                // that a sample mapped beyond the start counts as off the path).
                let on_segment = along.relu()?.minimum(&r0.sqrt()?)?;
                let on_ray = u.broadcast_mul(&on_segment)?.broadcast_add(&origin)?;
                let back = model.inverse(&on_ray)?;
                let state_loss = (&x - back)?.sqr()?.sum_keepdim(1)?.mean_all()?;
                components[2] = state_loss.to_dtype(DType::F64)?.to_scalar::<f64>()?;
                total = (total + (state_loss * config.state_path_weight)?)?;
            }
        }
        let total = match (&model.log_speed, config.time_weight > 0.0) {
            (Some(log_speed), true) => {
                let target = remaining.broadcast_mul(&log_speed.as_tensor().exp()?)?;
                let r = (y.sqr()?.sum_keepdim(1)? + 1e-30)?.sqrt()?;
                let scale = target.mean_all()?.sqr()?;
                let time_loss = (r - &target)?.sqr()?.mean_all()?.broadcast_div(&scale)?;
                (total + (time_loss * config.time_weight)?)?
            }
            _ => total,
        };
        let value = total.to_dtype(DType::F64)?.to_scalar::<f64>()?;
        if !value.is_finite() {
            return Err(FlowSkillError::NonFiniteLoss { step });
        }
        components[0] = vel_loss.to_dtype(DType::F64)?.to_scalar::<f64>()?;
        opt.backward_step(&total)?;
        history.push(value);
        progress(step, value);
    }
    let export = |v: &Var| -> candle_core::Result<Vec<f64>> {
        v.as_tensor().to_dtype(DType::F64)?.flatten_all()?.to_vec1()
    };
    let mut out = init.clone();
    for (w, l) in out.layers.iter_mut().zip(&model.layers) {
        w.w1 = export(&l.w1)?;
        w.b1 = export(&l.b1)?;
        w.ws = export(&l.ws)?;
        w.bs = export(&l.bs)?;
        w.wt = export(&l.wt)?;
        w.bt = export(&l.bt)?;
    }
    out.rate = export(&model.log_rate)?[0].exp();
    if let Some(v) = &model.log_speed {
        out.speed = export(v)?[0].exp();
        out.core = export(&model.log_core)?[0].exp();
    }
    out.validate()?;
    Ok((
        out,
        TrainReport {
            loss_history: history,
            final_components: components,
            samples: n,
        },
    ))
}

/// The normalised velocities of `weights` at normalised `states` (flat, `dim` per state) as
/// the trainer computes them (candle, f64: one pass through the layers, one tangent pass back
/// through their inverses), for tests against the inference path.
pub fn reference_velocities(
    weights: &FlowWeights,
    states: &[f64],
) -> Result<Vec<f64>, FlowSkillError> {
    weights.validate()?;
    let dev = Device::Cpu;
    let model = Model::new(weights, DType::F64, &dev)?;
    let x = Tensor::from_slice(states, (states.len() / weights.dim, weights.dim), &dev)?;
    Ok(model.velocity(&x)?.0.flatten_all()?.to_vec1()?)
}

/// `Φ⁻¹(y + Φ(0))` of latent states `y` (flat, `dim` per state) as the trainer's state-space
/// path loss computes it (candle, f64), for tests against [`crate::CouplingMap::state`].
#[cfg(test)]
pub(crate) fn reference_states(
    weights: &FlowWeights,
    latents: &[f64],
) -> Result<Vec<f64>, FlowSkillError> {
    let dev = Device::Cpu;
    let model = Model::new(weights, DType::F64, &dev)?;
    let dim = weights.dim;
    let zero: Vec<Tensor> = (0..dim)
        .map(|_| Tensor::zeros((1, 1), DType::F64, &dev))
        .collect::<candle_core::Result<_>>()?;
    let origin = Tensor::cat(&model.forward(zero, false)?.0, 1)?;
    let y = Tensor::from_slice(latents, (latents.len() / dim, dim), &dev)?;
    Ok(model
        .inverse(&y.broadcast_add(&origin)?)?
        .flatten_all()?
        .to_vec1()?)
}
