//! The skill in the scenario: either skill model behind one type, the geometry of a shape
//! (its extent, speed, horizon), and the reproduction of every demonstration with its scores
//! and contraction audit (`cargo xtask train-skill`, decision 0018).

use std::collections::BTreeMap;

use anyhow::{Context, Result, bail};
use fields::{
    ContractiveSystem, FieldError, IntegrateConfig, Matrix, OdeSolver, Rk4ThreeEighths, Samples,
    Trajectory, Vector, VectorField,
};
use formats::lasa::Shape;
use metrics::contraction::{generalised_max_eigenvalue, max_symmetric_eigenvalue};
use nalgebra::{Const, DimMin};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use skill_flow::FlowSkill;

use crate::Clock;

/// Bounding box of all demonstrations and its larger side (the shape's extent).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Extent {
    /// Lower corner.
    pub lo: [f64; 2],
    /// Upper corner.
    pub hi: [f64; 2],
    /// `max(hi − lo)`.
    pub size: f64,
}

/// The extent of a shape's demonstrations.
pub fn extent(shape: &Shape) -> Extent {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for d in &shape.demos {
        for p in d.trajectory.states().iter() {
            for c in 0..2 {
                lo[c] = lo[c].min(p[c]);
                hi[c] = hi[c].max(p[c]);
            }
        }
    }
    Extent {
        lo,
        hi,
        size: (hi[0] - lo[0]).max(hi[1] - lo[1]),
    }
}

/// The mean speed of a shape's demonstrations (dataset units per second).
pub fn mean_demo_speed(shape: &Shape) -> f64 {
    shape
        .demos
        .iter()
        .map(|d| {
            metrics::path_length(d.trajectory.states()).unwrap_or(0.0) / d.trajectory.duration()
        })
        .sum::<f64>()
        / shape.demos.len().max(1) as f64
}

/// Steps of a rollout that lasts `horizon_factor` × the longest demonstration, at the
/// demonstrations' mean sample interval.
pub fn rollout_steps(shape: &Shape, horizon_factor: f64) -> usize {
    let longest = shape
        .demos
        .iter()
        .map(|d| d.trajectory.duration())
        .fold(0.0, f64::max);
    (horizon_factor * longest / shape.dt).ceil() as usize
}

/// For each demonstration, the per-point DTW distance (relative to the extent) to its nearest
/// other demonstration: the demonstrations' own spread.
pub fn demo_spread(shape: &Shape, ext: &Extent) -> Result<Vec<f64>> {
    let demos: Vec<Trajectory> = shape.demos.iter().map(|d| d.trajectory.clone()).collect();
    crate::skill::demo_spread_of(&demos, ext.size)
}

/// One reproduction of a demonstration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReproductionScore {
    /// Demonstration number (1-based).
    pub demo: usize,
    /// Per-point DTW distance to the demonstration, relative to the extent.
    pub dtw_rel: f64,
    /// Distance of the rollout's last state from the goal, relative to the extent.
    pub end_rel: f64,
    /// Whether the rollout stopped at the speed tolerance (rather than the horizon).
    pub converged: bool,
    /// Steps taken.
    pub steps: usize,
}

/// The field's velocity at a point, for plots (zero where it fails).
pub fn velocity_or_zero<F: VectorField<2>>(f: &F, p: &Vector<2>) -> Vector<2> {
    f.velocity(p).unwrap_or_else(|_| Vector::<2>::zeros())
}

/// Which model a skill is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum SkillKind {
    /// The coupling-flow skill of `skill-flow` (contractive by construction in `J_φᵀJ_φ`).
    Flow,
    /// The paper's neural contractive dynamical system.
    Ncds,
}

impl SkillKind {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Flow => "flow",
            Self::Ncds => "ncds",
        }
    }
}

/// A trained skill of either kind, as one field.
#[derive(Debug, Clone)]
pub enum Skill<const D: usize> {
    /// A flow skill.
    Flow(FlowSkill<D>),
    /// An NCDS.
    Ncds(ncds::Ncds<D>),
}

impl<const D: usize> Skill<D> {
    /// The kind.
    pub fn kind(&self) -> SkillKind {
        match self {
            Self::Flow(_) => SkillKind::Flow,
            Self::Ncds(_) => SkillKind::Ncds,
        }
    }
}

macro_rules! both {
    ($self:expr, $s:ident => $e:expr) => {
        match $self {
            Skill::Flow($s) => $e,
            Skill::Ncds($s) => $e,
        }
    };
}

impl<const D: usize> VectorField<D> for Skill<D>
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    fn velocity(&self, x: &Vector<D>) -> Result<Vector<D>, FieldError> {
        both!(self, s => s.velocity(x))
    }
    fn jacobian(&self, x: &Vector<D>) -> Result<Matrix<D>, FieldError> {
        both!(self, s => s.jacobian(x))
    }
    fn velocity_and_jacobian(&self, x: &Vector<D>) -> Result<(Vector<D>, Matrix<D>), FieldError> {
        both!(self, s => s.velocity_and_jacobian(x))
    }
}

impl<const D: usize> ContractiveSystem<D> for Skill<D>
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    fn attractor(&self) -> Vector<D> {
        both!(self, s => s.attractor())
    }
    fn claimed_rate(&self) -> Option<f64> {
        both!(self, s => s.claimed_rate())
    }
    fn metric(&self, x: &Vector<D>) -> Matrix<D> {
        both!(self, s => s.metric(x))
    }
    fn metric_factor(
        &self,
        x: &Vector<D>,
        v: &Vector<D>,
    ) -> Result<(Matrix<D>, Matrix<D>), FieldError> {
        both!(self, s => s.metric_factor(x, v))
    }
}

/// Demonstrations of a skill of any dimension, with a name and the mean sample interval.
#[derive(Debug, Clone, PartialEq)]
pub struct SkillData {
    /// The name (a LASA shape, or shapes joined by `+`).
    pub name: String,
    /// Mean time step (s).
    pub dt: f64,
    /// The demonstrations.
    pub demos: Vec<Trajectory>,
}

impl SkillData {
    /// One LASA shape.
    pub fn from_shape(shape: &Shape) -> Self {
        Self {
            name: shape.name.to_string(),
            dt: shape.dt,
            demos: shape.demos.iter().map(|d| d.trajectory.clone()).collect(),
        }
    }

    /// LASA shapes side by side (LASA-4D, LASA-8D of the NCDS paper): demonstration `i` of
    /// every shape, coordinates concatenated in the order given, sample by sample on the
    /// first shape's time stamps (LASA's demonstrations all have 1000 samples).
    pub fn side_by_side(shapes: &[Shape]) -> Result<Self> {
        let Some(first) = shapes.first() else {
            bail!("no shapes to put side by side");
        };
        let count = shapes.iter().map(|s| s.demos.len()).min().unwrap_or(0);
        let mut demos = Vec::with_capacity(count);
        for i in 0..count {
            let base = &first.demos[i].trajectory;
            let n = base.len();
            let dim: usize = shapes.iter().map(|s| s.demos[i].trajectory.dim()).sum();
            let mut flat = Vec::with_capacity(n * dim);
            for k in 0..n {
                for s in shapes {
                    let t = &s.demos[i].trajectory;
                    if t.len() != n {
                        bail!(
                            "demonstration {} of {} has {} samples, of {} {n}",
                            i + 1,
                            s.name,
                            t.len(),
                            first.name
                        );
                    }
                    flat.extend_from_slice(t.states().get(k));
                }
            }
            demos.push(Trajectory::new(
                base.times().to_vec(),
                Samples::from_flat(dim, flat)?,
            )?);
        }
        Ok(Self {
            name: shapes.iter().map(|s| s.name).collect::<Vec<_>>().join("+"),
            dt: first.dt,
            demos,
        })
    }

    /// State dimension.
    pub fn dim(&self) -> usize {
        self.demos.first().map_or(0, |d| d.dim())
    }

    /// The bounding box of every demonstration and its largest side (the extent).
    pub fn bounds(&self) -> (Vec<f64>, Vec<f64>, f64) {
        let d = self.dim();
        let (mut lo, mut hi) = (vec![f64::INFINITY; d], vec![f64::NEG_INFINITY; d]);
        for t in &self.demos {
            for p in t.states().iter() {
                for c in 0..d {
                    lo[c] = lo[c].min(p[c]);
                    hi[c] = hi[c].max(p[c]);
                }
            }
        }
        let size = lo.iter().zip(&hi).map(|(l, h)| h - l).fold(0.0, f64::max);
        (lo, hi, size)
    }
}

/// Per demonstration, the per-point DTW distance (relative to `size`) to its nearest other
/// demonstration: the demonstrations' own spread.
pub fn demo_spread_of(demos: &[Trajectory], size: f64) -> Result<Vec<f64>> {
    let mut nearest = vec![f64::INFINITY; demos.len()];
    for (i, a) in demos.iter().enumerate() {
        for (j, b) in demos.iter().enumerate().skip(i + 1) {
            let v = metrics::dtw(a.states(), b.states())? / b.len() as f64 / size;
            nearest[i] = nearest[i].min(v);
            nearest[j] = nearest[j].min(v);
        }
    }
    Ok(nearest)
}

/// Settings of the scoring and the audit.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalConfig {
    /// Rollouts run for at most this multiple of the longest demonstration's duration.
    pub horizon_factor: f64,
    /// Rollouts stop once the speed falls below this fraction of the demonstrations' mean speed.
    pub stop_speed_fraction: f64,
    /// Audit grid points per axis in 2-D.
    pub audit_grid: usize,
    /// Audit points (seeded, uniform in the padded box) in more dimensions.
    pub audit_points: usize,
    /// Offset of the second rollout of each pair, as a fraction of the extent.
    pub pair_offset: f64,
    /// A point violates the claimed rate `c` when its generalised eigenvalue exceeds
    /// `−c + tolerance` (1/s).
    pub tolerance: f64,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            horizon_factor: 2.0,
            stop_speed_fraction: 1e-3,
            audit_grid: 50,
            audit_points: 2500,
            pair_offset: 0.01,
            tolerance: 1e-6,
        }
    }
}

/// The contraction audit of a skill in its own metric and in the identity metric.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricAudit {
    /// The model's metric: `"J_phi^T J_phi"` (flow) or `"identity"` (NCDS).
    pub metric: String,
    /// The claimed rate (1/s).
    pub rate: f64,
    /// Points audited (grid over the data box padded by 25 % of each side).
    pub grid_points: usize,
    /// Fraction of them where the generalised eigenvalue in the model's metric exceeds
    /// `−rate + tolerance` (or could not be evaluated).
    pub grid_fraction_violating: f64,
    /// The largest generalised eigenvalue plus the rate (≤ 0: the rate holds everywhere).
    pub grid_max_excess: f64,
    /// Fraction where the identity-metric eigenvalue is ≥ 0.
    pub identity_metric_grid_fraction_violating: f64,
    /// The largest identity-metric eigenvalue (1/s).
    pub identity_grid_max: f64,
    /// Pairs of rollouts `pair_offset` × extent apart: the largest
    /// `d(t) / (d(0) e^{−rate t})`, `d` the distance in the model's metric (latent distance
    /// for the flow, Euclidean for the NCDS); ≤ 1 up to the solver's error when the rate holds.
    pub pair_metric_max_ratio: f64,
    /// The largest Euclidean `max_t d(t)/d(0)` of the same pairs.
    pub pair_max_growth: f64,
    /// `sup‖Θ‖ · sup‖Θ⁻¹‖` over the grid (`M = ΘᵀΘ`): the Euclidean overshoot bound
    /// `‖δx(t)‖ ≤ bound · e^{−rate t} ‖δx(0)‖`.
    pub overshoot_bound: f64,
}

/// What `train-skill` reports for one skill (written as `report.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelReport {
    /// `"flow"` or `"ncds"`.
    pub model: String,
    /// Shape name.
    pub shape: String,
    /// State dimension.
    pub dim: usize,
    /// Whether the model came from the cache.
    pub cache_hit: bool,
    /// Training wall time (s) of the run that produced the model.
    pub train_seconds: f64,
    /// Final training loss.
    pub final_loss: f64,
    /// The extent (largest side of the demonstrations' box).
    pub extent: f64,
    /// Per-demo reproduction scores.
    pub reproductions: Vec<ReproductionScore>,
    /// Mean per-point DTW of the reproductions, relative to the extent.
    pub mean_dtw_fraction: f64,
    /// Mean of the demonstrations' own spread, same measure.
    pub spread_fraction: f64,
    /// `mean_dtw_fraction ≤ spread_fraction`.
    pub within_spread: bool,
    /// Largest distance of a reproduction's end from the goal, relative to the extent.
    pub max_end_fraction: f64,
    /// The contraction audit.
    pub audit: MetricAudit,
    /// Time of one velocity evaluation (µs), mean over the reproductions.
    pub velocity_eval_us: f64,
}

fn audit_states<const D: usize>(lo: &[f64], hi: &[f64], cfg: &EvalConfig) -> Vec<Vector<D>> {
    let pad: Vec<f64> = lo.iter().zip(hi).map(|(l, h)| 0.25 * (h - l)).collect();
    let lo = Vector::<D>::from_fn(|i, _| lo[i] - pad[i]);
    let hi = Vector::<D>::from_fn(|i, _| hi[i] + pad[i]);
    if D == 2 {
        return metrics::contraction::grid(&lo, &hi, cfg.audit_grid);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    (0..cfg.audit_points)
        .map(|_| Vector::<D>::from_fn(|i, _| lo[i] + (hi[i] - lo[i]) * rng.random::<f64>()))
        .collect()
}

/// The distance between two states in the skill's own metric (latent for a flow skill).
fn metric_distance<const D: usize>(
    skill: &Skill<D>,
    a: &Vector<D>,
    b: &Vector<D>,
) -> Result<f64, FieldError>
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    use fields::Diffeomorphism;
    match skill {
        Skill::Flow(s) => Ok((s.map().forward(a)? - s.map().forward(b)?).norm()),
        Skill::Ncds(_) => Ok((a - b).norm()),
    }
}

/// Spectral norm of `m` and of its inverse.
fn norms<const D: usize>(m: &Matrix<D>) -> (f64, f64) {
    let sv = nalgebra::DMatrix::from_column_slice(D, D, m.as_slice()).singular_values();
    let (max, min) = (sv.max(), sv.min());
    (max, if min > 0.0 { 1.0 / min } else { f64::INFINITY })
}

/// The reproductions of a skill's demonstrations: one per demonstration from its start.
#[derive(Debug, Clone)]
pub struct Reproduced {
    /// Their scores against the demonstrations.
    pub scores: Vec<ReproductionScore>,
    /// The rollouts.
    pub rollouts: Vec<Trajectory>,
    /// Mean time of one velocity evaluation in the rollouts (µs).
    pub velocity_eval_us: f64,
    /// The rollout settings: RK4 (3/8 rule) at the data's time step for `horizon_factor` ×
    /// the longest demonstration, stopping below `stop_speed_fraction` × the mean speed.
    pub config: IntegrateConfig,
}

/// Reproduces every demonstration of `data` with `skill` from its start and scores each
/// against its demonstration (per-point DTW and end offset, fractions of the extent).
pub fn reproduce<const D: usize, F: VectorField<D> + ContractiveSystem<D>>(
    data: &SkillData,
    skill: &F,
    horizon_factor: f64,
    stop_speed_fraction: f64,
    clock: &dyn Clock,
) -> Result<Reproduced> {
    let (_, _, size) = data.bounds();
    let demo_speed = data
        .demos
        .iter()
        .map(|d| metrics::path_length(d.states()).unwrap_or(0.0) / d.duration())
        .sum::<f64>()
        / data.demos.len().max(1) as f64;
    let longest = data.demos.iter().map(|d| d.duration()).fold(0.0, f64::max);
    let config = IntegrateConfig {
        dt: data.dt,
        max_steps: (horizon_factor * longest / data.dt).ceil() as usize,
        stop_speed: Some(stop_speed_fraction * demo_speed),
    };
    let mut runs = Vec::with_capacity(data.demos.len());
    let mut evals = 0usize;
    // Time the rollouts alone (the scoring below is not part of a control step).
    let start = clock.seconds();
    for (i, d) in data.demos.iter().enumerate() {
        let x0 = Vector::<D>::from_column_slice(d.states().get(0));
        let r = Rk4ThreeEighths
            .integrate(skill, &x0, &config)
            .with_context(|| format!("reproducing demo {}", i + 1))?;
        evals += r.stats.evaluations;
        runs.push(r);
    }
    let velocity_eval_us = (clock.seconds() - start) * 1e6 / evals.max(1) as f64;
    let goal = skill.attractor();
    let mut scores = Vec::with_capacity(runs.len());
    let mut rollouts = Vec::with_capacity(runs.len());
    for (i, (r, d)) in runs.into_iter().zip(&data.demos).enumerate() {
        let n = r.trajectory.len();
        let last = r
            .trajectory
            .states()
            .vector::<D>(n - 1)
            .unwrap_or_else(Vector::<D>::zeros);
        scores.push(ReproductionScore {
            demo: i + 1,
            dtw_rel: metrics::dtw(r.trajectory.states(), d.states())? / d.len() as f64 / size,
            end_rel: (last - goal).norm() / size,
            converged: r.stats.converged,
            steps: r.stats.steps,
        });
        rollouts.push(r.trajectory);
    }
    Ok(Reproduced {
        scores,
        rollouts,
        velocity_eval_us,
        config,
    })
}

/// Reproduces every demonstration with `skill`, scores the reproductions and audits the
/// contraction. Returns the report (training fields from `provenance`) and the rollouts.
pub fn evaluate<const D: usize>(
    data: &SkillData,
    skill: &Skill<D>,
    cfg: &EvalConfig,
    provenance: &BTreeMap<String, String>,
    cache_hit: bool,
    clock: &dyn Clock,
) -> Result<(ModelReport, Vec<Trajectory>)>
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    if data.dim() != D {
        bail!("{} has dimension {}, the skill {D}", data.name, data.dim());
    }
    let (lo, hi, size) = data.bounds();
    let spread = demo_spread_of(&data.demos, size)?;
    let Reproduced {
        scores,
        rollouts,
        velocity_eval_us,
        config: roll_cfg,
    } = reproduce(
        data,
        skill,
        cfg.horizon_factor,
        cfg.stop_speed_fraction,
        clock,
    )?;
    let goal = skill.attractor();
    let start_of = |d: &Trajectory| Vector::<D>::from_column_slice(d.states().get(0));
    // The audit: generalised eigenvalue in the model's metric and the identity one.
    let rate = skill.claimed_rate().unwrap_or(0.0);
    let states = audit_states::<D>(&lo, &hi, cfg);
    let (mut own_bad, mut id_bad) = (0usize, 0usize);
    let (mut own_max, mut id_max) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    let (mut theta_sup, mut theta_inv_sup): (f64, f64) = (0.0, 0.0);
    for x in &states {
        let Ok((f, df)) = skill.velocity_and_jacobian(x) else {
            own_bad += 1;
            id_bad += 1;
            continue;
        };
        let id = max_symmetric_eigenvalue(&df);
        id_max = id_max.max(id);
        id_bad += usize::from(id.is_nan() || id >= 0.0);
        let own = skill
            .metric_factor(x, &f)
            .ok()
            .and_then(|(theta, theta_dot)| {
                let (n, ni) = norms(&theta);
                theta_sup = theta_sup.max(n);
                theta_inv_sup = theta_inv_sup.max(ni);
                generalised_max_eigenvalue(&theta, &theta_dot, &df)
            });
        match own {
            Some(mu) => {
                own_max = own_max.max(mu);
                own_bad += usize::from(mu.is_nan() || mu > -rate + cfg.tolerance);
            }
            None => own_bad += 1,
        }
    }
    // Pairs of nearby fixed-horizon rollouts from every start.
    let pair_cfg = IntegrateConfig {
        stop_speed: None,
        ..roll_cfg
    };
    let offset = Vector::<D>::repeat(cfg.pair_offset * size / (D as f64).sqrt());
    let (mut ratio_max, mut growth_max): (f64, f64) = (0.0, 0.0);
    for d in &data.demos {
        let x0 = start_of(d);
        let a = Rk4ThreeEighths.integrate(skill, &x0, &pair_cfg)?.trajectory;
        let b = Rk4ThreeEighths
            .integrate(skill, &(x0 + offset), &pair_cfg)?
            .trajectory;
        let n = a.len().min(b.len());
        let at = |t: &Trajectory, i: usize| t.states().vector::<D>(i).unwrap_or(goal);
        let m0 = metric_distance(skill, &at(&a, 0), &at(&b, 0))?;
        let e0 = (at(&a, 0) - at(&b, 0)).norm();
        for i in 0..n {
            let m = metric_distance(skill, &at(&a, i), &at(&b, i))?;
            ratio_max = ratio_max.max(m / (m0 * (-rate * a.times()[i]).exp()));
            growth_max = growth_max.max((at(&a, i) - at(&b, i)).norm() / e0);
        }
    }
    let points = states.len().max(1) as f64;
    let audit = MetricAudit {
        metric: match skill.kind() {
            SkillKind::Flow => "J_phi^T J_phi".into(),
            SkillKind::Ncds => "identity".into(),
        },
        rate,
        grid_points: states.len(),
        grid_fraction_violating: own_bad as f64 / points,
        grid_max_excess: own_max + rate,
        identity_metric_grid_fraction_violating: id_bad as f64 / points,
        identity_grid_max: id_max,
        pair_metric_max_ratio: ratio_max,
        pair_max_growth: growth_max,
        overshoot_bound: theta_sup * theta_inv_sup,
    };
    let num = |k: &str| {
        provenance
            .get(k)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    let mean_dtw_fraction = scores.iter().map(|s| s.dtw_rel).sum::<f64>() / scores.len() as f64;
    let spread_fraction = spread.iter().sum::<f64>() / spread.len() as f64;
    Ok((
        ModelReport {
            model: skill.kind().name().into(),
            shape: data.name.clone(),
            dim: D,
            cache_hit,
            train_seconds: num("train_seconds"),
            final_loss: num("final_loss"),
            extent: size,
            max_end_fraction: scores.iter().map(|s| s.end_rel).fold(0.0, f64::max),
            reproductions: scores,
            mean_dtw_fraction,
            spread_fraction,
            within_spread: mean_dtw_fraction <= spread_fraction,
            audit,
            velocity_eval_us,
        },
        rollouts,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(name: &str, n: usize, offset: f64) -> Trajectory {
        let times = (0..n).map(|i| i as f64).collect();
        let states = (0..n).flat_map(|i| [i as f64 + offset, 0.0]).collect();
        Trajectory::new(times, Samples::from_flat(2, states).unwrap()).unwrap_or_else(|e| {
            panic!("{name}: {e}");
        })
    }

    #[test]
    fn side_by_side_concatenates_coordinates_and_refuses_unequal_lengths() {
        let shape = |name: &'static str, n: usize, offset: f64| Shape {
            name,
            dt: 1.0,
            demos: vec![formats::lasa::Demonstration {
                trajectory: line(name, n, offset),
                accelerations: Samples::new(2).unwrap(),
            }],
        };
        let joined = SkillData::side_by_side(&[shape("A", 3, 0.0), shape("B", 3, 10.0)]).unwrap();
        assert_eq!(joined.name, "A+B");
        assert_eq!(joined.dim(), 4);
        assert_eq!(joined.demos[0].states().get(2), &[2.0, 0.0, 12.0, 0.0]);
        let err = SkillData::side_by_side(&[shape("A", 3, 0.0), shape("B", 4, 0.0)]).unwrap_err();
        assert!(err.to_string().contains("has 4 samples"), "{err}");
    }
}
