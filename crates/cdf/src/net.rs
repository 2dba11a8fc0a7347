//! A smooth network distilled from the exact-by-construction field: the signed distance as a
//! softplus MLP of ten features of the point and the configuration, differentiated along the
//! joints only, and the trait both fields answer through.

use fields::Vector;
use kinematics_panda::{ARM_JOINTS, Panda, RobotHulls};
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use sdf_mlp::{Activation, MlpAlong, MlpWeights, TrainConfig, TrainReport, train_along};

use crate::data::Grid;
use crate::error::CdfError;
use crate::field::{Cdf, CdfJet, Estimate, NO_TOUCH, PointConfigField, trusted_plane};

type Q = Vector<ARM_JOINTS>;

/// The network's inputs: `(κ r, κ z, q₁ − φ, φ, q₂, …, q₇)` for a point at radius `r`,
/// height `z` and angle `φ` about joint 1's axis (`κ` = [`FEATURE_PER_METRE`]).
pub const FEATURES: usize = 10;

/// Feature units per metre of `r` and `z`, so that a point's coordinates span about as many
/// units as the joints' radians.
pub const FEATURE_PER_METRE: f64 = 2.5;

/// The features that are joints: `q₁ − φ` and `q₂ … q₇`, in joint order, so the network's
/// derivatives along them are `∇_q`.
const JOINT_FEATURES: [usize; ARM_JOINTS] = [2, 4, 5, 6, 7, 8, 9];

/// Points a batched query turns into features at a time (on the stack).
const BATCH: usize = 64;

/// The distilled field: a softplus network of the [`FEATURES`] of a point and a
/// configuration, trained on the signed distance of a [`Cdf`] (its distance, negative where
/// the exact distance says the point is inside the robot) with its joint gradient. Smooth in
/// `q` to every order, so SDC's `J_ψ` has the second derivative it needs; defined on the same
/// `(r, z)` grid as its teacher, [`NO_TOUCH`] beyond.
#[derive(Debug, Clone, PartialEq)]
pub struct CdfNet {
    net: MlpAlong<FEATURES>,
    grid: Grid,
}

impl CdfNet {
    /// The field of trained `weights` (input dimension [`FEATURES`]) over `grid`.
    pub fn new(weights: MlpWeights, grid: Grid) -> Result<Self, CdfError> {
        let net = MlpAlong::new(weights, &JOINT_FEATURES)
            .map_err(|e| CdfError::Mismatch(format!("the network: {e}")))?;
        Ok(Self { net, grid })
    }

    /// The weights.
    pub fn weights(&self) -> &MlpWeights {
        self.net.weights()
    }

    /// The grid it is defined over.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The features of `(p, q)`, or `None` where `p` is beyond the grid (or not finite).
    pub fn features(&self, p: &Point3<f64>, q: &Q) -> Option<Vector<FEATURES>> {
        let g = &self.grid;
        let r = p.x.hypot(p.y);
        let reach = |x: f64, x0: f64, n: usize| {
            let u = (x - x0) / g.spacing;
            (0.0..=(n - 1) as f64).contains(&u)
        };
        if !(reach(r, g.r0, g.nr) && reach(p.z, g.z0, g.nz)) {
            return None;
        }
        let phi = if r > 0.0 { p.y.atan2(p.x) } else { 0.0 };
        let mut x = Vector::<FEATURES>::zeros();
        x[0] = FEATURE_PER_METRE * r;
        x[1] = FEATURE_PER_METRE * p.z;
        x[2] = q[0] - phi;
        x[3] = phi;
        for i in 1..ARM_JOINTS {
            x[3 + i] = q[i];
        }
        Some(x)
    }
}

impl PointConfigField for CdfNet {
    fn is_signed(&self) -> bool {
        true
    }

    fn jet(&self, p: &Point3<f64>, q: &Q, hessian: bool) -> Result<CdfJet, CdfError> {
        if !q.iter().all(|v| v.is_finite()) {
            return Err(CdfError::NonFinite("configuration"));
        }
        if !p.coords.iter().all(|v| v.is_finite()) {
            return Err(CdfError::NonFinite("point"));
        }
        let mut jet = CdfJet::none();
        let Some(x) = self.features(p, q) else {
            return Ok(jet);
        };
        let a = self.net.jet(&x, hessian);
        jet.distance = a.value;
        for k in 0..ARM_JOINTS {
            jet.grad[k] = a.grad[k];
            for l in 0..ARM_JOINTS {
                jet.hess[(k, l)] = a.hess[k][l];
            }
        }
        Ok(jet)
    }

    fn values(&self, points: &[Point3<f64>], q: &Q, out: &mut [f64]) {
        assert_eq!(points.len(), out.len(), "one output per point");
        if !q.iter().all(|v| v.is_finite()) {
            out.fill(NO_TOUCH);
            return;
        }
        let mut xs = [Vector::<FEATURES>::zeros(); BATCH];
        let mut found = [0.0; BATCH];
        let mut slot = [usize::MAX; BATCH];
        for (chunk, values) in points.chunks(BATCH).zip(out.chunks_mut(BATCH)) {
            let mut n = 0;
            for (k, p) in chunk.iter().enumerate() {
                values[k] = NO_TOUCH;
                if let Some(x) = self.features(p, q) {
                    xs[n] = x;
                    slot[n] = k;
                    n += 1;
                }
            }
            self.net.values(&xs[..n], &mut found[..n]);
            for (v, &k) in found[..n].iter().zip(&slot[..n]) {
                values[k] = *v;
            }
        }
    }
}

/// How [`distill`] samples its teacher and trains.
#[derive(Debug, Clone, PartialEq)]
pub struct DistillConfig {
    /// Samples of a point and a configuration.
    pub samples: usize,
    /// Fraction of them with the configuration near the touching set (a stored touching
    /// prefix, turned to the point's angle, moved by [`DistillConfig::noise`]); the rest are
    /// uniform within the joint limits.
    pub near_fraction: f64,
    /// Standard deviation (rad) of the normal move per prefix joint of the near samples.
    pub noise: f64,
    /// The network and its training (the activation must be softplus).
    pub train: TrainConfig,
    /// Seed of the samples.
    pub seed: u64,
}

impl Default for DistillConfig {
    fn default() -> Self {
        Self {
            samples: 400_000,
            near_fraction: 0.5,
            noise: 0.3,
            train: TrainConfig {
                hidden: vec![128, 96, 64],
                activation: Activation::Softplus { beta: 10.0 },
                epochs: 20,
                batch_size: 2048,
                learning_rate: 3e-3,
                final_learning_rate: 3e-5,
                clamp: std::f64::consts::PI,
                loss_weights: [1.0, 0.1, 0.1, 0.0],
                near_fraction: 0.3,
                band: 0.3,
                seed: 23,
                dtype: sdf_mlp::DType::F32,
            },
            seed: 23,
        }
    }
}

/// The labelled samples of a distillation, ready to train on.
#[derive(Debug, Clone, PartialEq)]
pub struct DistillSamples {
    /// The features of each sample.
    pub features: Vec<Vector<FEATURES>>,
    /// The signed targets (rad).
    pub values: Vec<f64>,
    /// Their joint gradients, seven per sample.
    pub grads: Vec<f64>,
    /// Samples near the touching set.
    pub near: usize,
    /// Samples inside the robot (negative targets).
    pub inside: usize,
}

/// One labelled sample: the features, the signed target and its joint gradient.
pub(crate) struct Sample {
    /// The point and the configuration (the tests ask the network at them).
    #[cfg_attr(not(test), expect(dead_code, reason = "read by the tests only"))]
    pub(crate) p: Point3<f64>,
    #[cfg_attr(not(test), expect(dead_code, reason = "read by the tests only"))]
    pub(crate) q: Q,
    pub(crate) x: Vector<FEATURES>,
    pub(crate) value: f64,
    pub(crate) grad: Q,
    pub(crate) near: bool,
}

/// Distils `teacher` into a [`CdfNet`]: [`distillation_samples`], then
/// [`train_distilled`] on them, with the training's report.
pub fn distill(
    teacher: &Cdf,
    panda: &Panda,
    hulls: &RobotHulls,
    config: &DistillConfig,
    progress: impl FnMut(usize, f64),
) -> Result<(CdfNet, TrainReport), CdfError> {
    let samples = distillation_samples(teacher, panda, hulls, config)?;
    train_distilled(teacher, &samples, config, progress)
}

/// `config.samples` seeded pairs of a point (uniform over the teacher's grid in `(r, z)`, at
/// a uniform angle) and a configuration, labelled with the teacher's distance and gradient,
/// signed by the exact distance of `hulls` at the configuration (negative inside). Each
/// sample draws from its own stream, so the set does not depend on the thread count.
pub fn distillation_samples(
    teacher: &Cdf,
    panda: &Panda,
    hulls: &RobotHulls,
    config: &DistillConfig,
) -> Result<DistillSamples, CdfError> {
    check(config)?;
    let shape = CdfNet::new(
        MlpWeights::initial(
            FEATURES,
            &config.train.hidden,
            config.train.activation,
            vec![0.0; FEATURES],
            1.0,
            0,
        )
        .map_err(|e| CdfError::Config(e.to_string()))?,
        teacher.data().grid,
    )?;
    let near_count = (config.near_fraction * config.samples as f64).round() as usize;
    let samples: Vec<Sample> = (0..config.samples)
        .into_par_iter()
        .map(|k| {
            let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
            rng.set_stream(k as u64);
            sample(
                teacher,
                panda,
                hulls,
                &shape,
                k < near_count,
                config.noise,
                &mut rng,
            )
        })
        .collect::<Result<_, _>>()?;
    Ok(DistillSamples {
        features: samples.iter().map(|s| s.x).collect(),
        values: samples.iter().map(|s| s.value).collect(),
        grads: samples
            .iter()
            .flat_map(|s| s.grad.iter().copied())
            .collect(),
        near: samples.iter().filter(|s| s.near).count(),
        inside: samples.iter().filter(|s| s.value < 0.0).count(),
    })
}

/// Trains the network on `samples` with [`sdf_mlp::train_along`] (gradient and Eikonal
/// losses along the joints), over `teacher`'s grid, inputs centred on the grid and the joint
/// ranges. `progress(epoch, loss)` after each epoch.
pub fn train_distilled(
    teacher: &Cdf,
    samples: &DistillSamples,
    config: &DistillConfig,
    progress: impl FnMut(usize, f64),
) -> Result<(CdfNet, TrainReport), CdfError> {
    check(config)?;
    let data = teacher.data();
    let grid = data.grid;
    let mut offset = Vector::<FEATURES>::zeros();
    let middle = |x0: f64, n: usize| x0 + 0.5 * grid.spacing * (n - 1) as f64;
    offset[0] = FEATURE_PER_METRE * middle(grid.r0, grid.nr);
    offset[1] = FEATURE_PER_METRE * middle(grid.z0, grid.nz);
    for i in 1..ARM_JOINTS {
        offset[3 + i] = 0.5 * (data.limits[i][0] + data.limits[i][1]);
    }
    let (weights, report) = train_along(
        &samples.features,
        &samples.values,
        &samples.grads,
        &JOINT_FEATURES,
        offset,
        1.0,
        &config.train,
        progress,
    )
    .map_err(|e| CdfError::Config(format!("training the network: {e}")))?;
    Ok((CdfNet::new(weights, grid)?, report))
}

/// The settings' domain: samples, a near fraction in `[0, 1]`, noise ≥ 0, softplus.
fn check(config: &DistillConfig) -> Result<(), CdfError> {
    if config.samples == 0
        || !(0.0..=1.0).contains(&config.near_fraction)
        || !(config.noise.is_finite() && config.noise >= 0.0)
    {
        return Err(CdfError::Config(format!(
            "distillation needs samples > 0, near_fraction in [0, 1] and noise ≥ 0 (got {}, {}, {})",
            config.samples, config.near_fraction, config.noise
        )));
    }
    if !matches!(config.train.activation, Activation::Softplus { .. }) {
        return Err(CdfError::Config(
            "the distilled field must be smooth: use a softplus activation".into(),
        ));
    }
    Ok(())
}

/// One labelled sample (see [`distill`]); a near sample falls back to a uniform
/// configuration where the point's cell holds no touching prefix.
pub(crate) fn sample(
    teacher: &Cdf,
    panda: &Panda,
    hulls: &RobotHulls,
    shape: &CdfNet,
    near: bool,
    noise: f64,
    rng: &mut ChaCha8Rng,
) -> Result<Sample, CdfError> {
    let data = teacher.data();
    let g = data.grid;
    let limits = data.limits;
    let (i, j) = (rng.random_range(0..g.nr - 1), rng.random_range(0..g.nz - 1));
    let (fu, fv): (f64, f64) = (rng.random(), rng.random());
    let r = g.r0 + g.spacing * (i as f64 + fu);
    let z = g.z0 + g.spacing * (j as f64 + fv);
    let phi = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let p = Point3::new(r * phi.cos(), r * phi.sin(), z);
    let mut q = Q::from_fn(|k, _| rng.random_range(limits[k][0]..limits[k][1]));
    let mut is_near = false;
    // For a near sample, the touching configuration it was moved from, with its normal.
    let mut origin: Option<(Q, Q, usize)> = None;
    if near {
        let node = (j + usize::from(fv > 0.5)) * g.nr + i + usize::from(fu > 0.5);
        let sets = &data.nodes[node];
        let total: usize = sets.iter().map(|s| s.len()).sum();
        if total > 0 {
            let mut pick = rng.random_range(0..total);
            let set = sets
                .iter()
                .find(|s| {
                    let inside = pick < s.len();
                    if !inside {
                        pick -= s.len();
                    }
                    inside
                })
                .expect("pick is below the total");
            let z = set.prefix(pick);
            // Turned by φ, or φ ± 2π where that keeps joint 1 within its limits.
            let turned = [
                phi,
                phi - std::f64::consts::TAU,
                phi + std::f64::consts::TAU,
            ]
            .into_iter()
            .map(|t| z[0] + t)
            .find(|z0| (limits[0][0]..=limits[0][1]).contains(z0));
            if let Some(z0) = turned {
                q[0] = z0;
                q.as_mut_slice()[1..set.joints].copy_from_slice(&z[1..]);
                let (mut touching, mut normal) = (Q::zeros(), Q::zeros());
                for k in 0..set.joints {
                    touching[k] = q[k];
                    normal[k] = set.normal(pick)[k];
                    let step: f64 = rng.sample(rand_distr::StandardNormal);
                    q[k] = (q[k] + noise * step).clamp(limits[k][0], limits[k][1]);
                }
                origin = Some((touching, normal, set.joints));
                is_near = true;
            }
        }
    }
    let mut jet = teacher.unsigned(&p, &q)?;
    // A near sample knows a touching configuration of its own, at the point's nearest node:
    // read the teacher's way from it too, and keep the nearer (the teacher's nearest stored
    // configuration is often another, farther one).
    if let Some((touching, normal, joints)) = origin {
        let mut delta = Q::zeros();
        for k in 0..joints {
            delta[k] = q[k] - touching[k];
        }
        let (value, grad) = match teacher.estimate() {
            Estimate::Point => {
                let rho = delta.norm();
                (rho, if rho > 0.0 { delta / rho } else { Q::zeros() })
            }
            Estimate::Plane => {
                let (v, g, _) = trusted_plane(&delta, &normal, joints, f64::INFINITY);
                (v, g)
            }
            Estimate::Trusted(t) => {
                let (v, g, _) = trusted_plane(&delta, &normal, joints, t);
                (v, g)
            }
        };
        if value < jet.distance {
            jet.distance = value;
            jet.grad = grad;
        }
    }
    let robot = hulls.posed(&panda.forward_kinematics(&q));
    let sign = if robot.contains(&p) { -1.0 } else { 1.0 };
    let x = shape
        .features(&p, &q)
        .expect("the point was drawn within the grid");
    Ok(Sample {
        p,
        q,
        x,
        value: sign * jet.distance,
        grad: jet.grad * sign,
        near: is_near,
    })
}
