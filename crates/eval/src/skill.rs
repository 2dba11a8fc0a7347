//! Learning a LASA skill end to end: train (or reuse a cached model), reproduce every
//! demonstration from its start, score the reproductions against the demonstrations' own
//! spread, and audit the contraction of the learned field.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use fields::{ContractiveSystem, IntegrateConfig, OdeSolver, Rk4ThreeEighths, Trajectory, Vector};
use formats::lasa::Shape;
use metrics::contraction::{self, EigenStats};
use ncds::{Ncds, TrainConfig};
use scenario::skill::{Extent, ReproductionScore, demo_spread, extent};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// Settings of a skill run beyond training.
#[derive(Debug, Clone, PartialEq)]
pub struct SkillConfig {
    /// Training settings.
    pub train: TrainConfig,
    /// Rollouts run for at most this multiple of the longest demonstration's duration.
    pub horizon_factor: f64,
    /// Rollouts stop once the speed falls below this fraction of the demonstrations' mean speed.
    pub stop_speed_fraction: f64,
    /// Audit grid points per axis.
    pub audit_grid: usize,
    /// Offset of the second rollout of each convergence pair, as a fraction of the extent.
    pub pair_offset: f64,
}

impl Default for SkillConfig {
    fn default() -> Self {
        Self {
            train: TrainConfig::default(),
            horizon_factor: 2.0,
            stop_speed_fraction: 1e-3,
            audit_grid: 50,
            pair_offset: 0.01,
        }
    }
}

/// Identifies a training run: model format, config and the exact data.
pub fn cache_key(shape: &Shape, config: &TrainConfig) -> String {
    let mut h = Sha256::new();
    h.update(
        format!(
            "sdt-ncds v{} trainer {} {:?} {}",
            crate::model_file::VERSION,
            ncds::TRAINER_REVISION,
            config,
            shape.name
        )
        .as_bytes(),
    );
    for d in &shape.demos {
        for v in d
            .trajectory
            .times()
            .iter()
            .chain(d.trajectory.states().as_flat())
        {
            h.update(v.to_le_bytes());
        }
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// The audit of the learned field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AuditReport {
    /// Grid points per axis over the data box padded by 50 % (25 % of each side on both ends).
    pub grid_per_axis: usize,
    /// Largest eigenvalue of the symmetric Jacobian on the grid: max (1/s).
    pub grid_max: f64,
    /// ... its mean (1/s).
    pub grid_mean: f64,
    /// ... the fraction of grid points where it is ≥ 0.
    pub grid_fraction_non_negative: f64,
    /// The same along the reproductions: max (1/s).
    pub rollout_max: f64,
    /// ... fraction of rollout states where it is ≥ 0.
    pub rollout_fraction_non_negative: f64,
    /// Pairs of rollouts started `pair_offset` × extent apart: smallest average rate (1/s).
    pub pair_rate_min: f64,
    /// ... mean average rate (1/s).
    pub pair_rate_mean: f64,
    /// ... the largest `max_t d(t)/d(0)` (above 1: some pair separated for a while).
    pub pair_max_growth: f64,
    /// The rate the model claims (min ε / time scale, 1/s).
    pub claimed_rate: f64,
}

fn audit_from(
    stats_grid: EigenStats,
    stats_roll: EigenStats,
    pairs: &[contraction::PairConvergence],
    claimed: f64,
    per_axis: usize,
) -> AuditReport {
    AuditReport {
        grid_per_axis: per_axis,
        grid_max: stats_grid.max,
        grid_mean: stats_grid.mean,
        grid_fraction_non_negative: stats_grid.fraction_non_negative,
        rollout_max: stats_roll.max,
        rollout_fraction_non_negative: stats_roll.fraction_non_negative,
        pair_rate_min: pairs.iter().map(|p| p.rate).fold(f64::INFINITY, f64::min),
        pair_rate_mean: pairs.iter().map(|p| p.rate).sum::<f64>() / pairs.len().max(1) as f64,
        pair_max_growth: pairs.iter().map(|p| p.max_growth).fold(0.0, f64::max),
        claimed_rate: claimed,
    }
}

/// Everything a skill run reports (written as `report.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkillReport {
    /// Shape name.
    pub shape: String,
    /// Whether the model came from the cache.
    pub cache_hit: bool,
    /// Training wall time (s) of the run that produced the model.
    pub train_seconds: f64,
    /// Epochs trained.
    pub epochs: usize,
    /// Final mean loss and its parts `[L_Jac, L_noise, L_ε]`.
    pub final_loss: f64,
    /// See `final_loss`.
    pub final_components: [f64; 3],
    /// Mean loss every 10 epochs.
    pub loss_every_10_epochs: Vec<f64>,
    /// The shape's extent.
    pub extent: Extent,
    /// Per-demo reproduction scores.
    pub reproductions: Vec<ReproductionScore>,
    /// Mean of `dtw_rel` over the demos.
    pub mean_dtw_rel: f64,
    /// Largest `end_rel`.
    pub max_end_rel: f64,
    /// Mean of the demonstrations' own spread (same measure as `dtw_rel`).
    pub demo_spread: f64,
    /// `mean_dtw_rel ≤ demo_spread`.
    pub reproduces_within_spread: bool,
    /// The contraction audit.
    pub audit: AuditReport,
    /// Time of one velocity evaluation (µs), mean over the rollouts' evaluations.
    pub velocity_eval_us: f64,
}

/// A trained (or cached) skill with its rollouts.
pub struct SkillRun {
    /// The model.
    pub model: Ncds<2>,
    /// The report.
    pub report: SkillReport,
    /// The reproductions, one per demonstration.
    pub rollouts: Vec<Trajectory>,
}

/// The trained weights of a skill: loaded from `dir` when its model's cache key matches `shape`
/// and `train`, else trained and saved there. Returns the weights, their provenance and whether
/// they came from the cache.
pub fn train_or_load(
    shape: &Shape,
    train: &TrainConfig,
    dir: &Path,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<(ncds::NcdsWeights, BTreeMap<String, String>, bool)> {
    use crate::skill_model::{Cached, look_up};
    let key = cache_key(shape, train);
    let cached = look_up(
        dir,
        &key,
        |d| crate::model_file::load_meta(d).map(|m| m.provenance),
        |d| crate::model_file::load(d).map(|(w, m)| (w, m.provenance)),
    );
    let unreadable = match cached {
        Cached::Hit(w, prov) => return Ok((w, prov, true)),
        Cached::Absent => None,
        Cached::Unreadable(why) => Some(why),
    };
    let demos: Vec<Trajectory> = shape.demos.iter().map(|d| d.trajectory.clone()).collect();
    let start = Instant::now();
    let (w, rep) =
        ncds::train(&demos, train, progress).with_context(|| format!("training {}", shape.name))?;
    let secs = start.elapsed().as_secs_f64();
    let mut prov = crate::skill_model::training_provenance(
        &key,
        shape.name,
        &format!("{train:?}"),
        secs,
        &rep.loss_history,
        &format!("{:?}", rep.final_components),
        "epochs",
    );
    prov.insert("epochs".into(), rep.loss_history.len().to_string());
    if let Some(why) = unreadable {
        prov.insert(crate::skill_model::REPLACED_UNREADABLE.into(), why);
    }
    crate::model_file::save(dir, &w, prov.clone())?;
    Ok((w, prov, false))
}

/// Trains (or loads from `dir` when the cache key matches) and evaluates a skill; writes the
/// model into `dir`. `progress` gets `(epoch, loss)` during training.
pub fn run(
    shape: &Shape,
    config: &SkillConfig,
    dir: &Path,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<SkillRun> {
    let (weights, meta_prov, cache_hit) = train_or_load(shape, &config.train, dir, progress)?;
    let model = Ncds::<2>::new(&weights)?;
    let ext = extent(shape);
    let spread = demo_spread(shape, &ext)?;
    let scenario::skill::Reproduced {
        scores,
        rollouts,
        velocity_eval_us,
        config: roll_cfg,
    } = scenario::skill::reproduce(
        &scenario::skill::SkillData::from_shape(shape),
        &model,
        config.horizon_factor,
        config.stop_speed_fraction,
        &crate::WallClock::start(),
    )?;
    // Audit: grid over the padded box, the rollouts, and pairs of nearby fixed-horizon rollouts.
    let pad = [
        0.25 * (ext.hi[0] - ext.lo[0]),
        0.25 * (ext.hi[1] - ext.lo[1]),
    ];
    let lo = Vector::<2>::new(ext.lo[0] - pad[0], ext.lo[1] - pad[1]);
    let hi = Vector::<2>::new(ext.hi[0] + pad[0], ext.hi[1] + pad[1]);
    let grid_stats =
        contraction::eigen_stats(&model, contraction::grid(&lo, &hi, config.audit_grid))?;
    let roll_states: Vec<Vector<2>> = rollouts
        .iter()
        .flat_map(|t| {
            t.states()
                .iter()
                .map(Vector::<2>::from_column_slice)
                .collect::<Vec<_>>()
        })
        .collect();
    let roll_stats = contraction::eigen_stats(&model, roll_states)?;
    let pair_cfg = IntegrateConfig {
        stop_speed: None,
        ..roll_cfg
    };
    let offset = Vector::<2>::new(1.0, 1.0) * (config.pair_offset * ext.size / 2f64.sqrt());
    let mut pairs = Vec::new();
    for d in &shape.demos {
        let x0 = Vector::<2>::from_column_slice(d.trajectory.states().get(0));
        let a = Rk4ThreeEighths.integrate(&model, &x0, &pair_cfg)?;
        let b = Rk4ThreeEighths.integrate(&model, &(x0 + offset), &pair_cfg)?;
        pairs.push(contraction::pair_convergence(&a.trajectory, &b.trajectory)?);
    }
    let audit = audit_from(
        grid_stats,
        roll_stats,
        &pairs,
        model.claimed_rate().unwrap_or(0.0),
        config.audit_grid,
    );
    let mean_dtw_rel = scores.iter().map(|s| s.dtw_rel).sum::<f64>() / scores.len() as f64;
    let demo_spread = spread.iter().sum::<f64>() / spread.len() as f64;
    let num = |k: &str| {
        meta_prov
            .get(k)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    let report = SkillReport {
        shape: shape.name.to_string(),
        cache_hit,
        train_seconds: num("train_seconds"),
        epochs: num("epochs") as usize,
        final_loss: num("final_loss"),
        final_components: parse_triple(
            meta_prov
                .get("final_components")
                .map(String::as_str)
                .unwrap_or(""),
        ),
        loss_every_10_epochs: meta_prov
            .get("loss_every_10_epochs")
            .map(|s| s.split(' ').filter_map(|v| v.parse().ok()).collect())
            .unwrap_or_default(),
        extent: ext,
        mean_dtw_rel,
        max_end_rel: scores.iter().map(|s| s.end_rel).fold(0.0, f64::max),
        reproductions: scores,
        demo_spread,
        reproduces_within_spread: mean_dtw_rel <= demo_spread,
        audit,
        velocity_eval_us,
    };
    Ok(SkillRun {
        model,
        report,
        rollouts,
    })
}

fn parse_triple(s: &str) -> [f64; 3] {
    let v: Vec<f64> = s
        .trim_matches(|c| c == '[' || c == ']')
        .split(',')
        .filter_map(|x| x.trim().parse().ok())
        .collect();
    [0, 1, 2].map(|i| v.get(i).copied().unwrap_or(f64::NAN))
}
