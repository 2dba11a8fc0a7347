//! Learning a LASA skill end to end: train (or reuse a cached model), reproduce every
//! demonstration from its start, score the reproductions against the demonstrations' own
//! spread, and audit the contraction of the learned field.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use fields::{
    ContractiveSystem, IntegrateConfig, OdeSolver, Rk4ThreeEighths, Trajectory, Vector, VectorField,
};
use metrics::contraction::{self, EigenStats};
use ncds::{Ncds, TrainConfig};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use formats::lasa::Shape;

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
    crate::skill_model::demo_spread_of(&demos, ext.size)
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
    let crate::skill_model::Reproduced {
        scores,
        rollouts,
        velocity_eval_us,
        config: roll_cfg,
    } = crate::skill_model::reproduce(
        &crate::skill_model::SkillData::from_shape(shape),
        &model,
        config.horizon_factor,
        config.stop_speed_fraction,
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

/// The reproductions as CSV: `demo,t,x0,x1`.
pub fn reproductions_csv(rollouts: &[Trajectory]) -> String {
    crate::skill_model::reproductions_csv(rollouts)
}

/// The field's velocity at a point, for plots (zero where it fails).
pub fn velocity_or_zero<F: VectorField<2>>(f: &F, p: &Vector<2>) -> Vector<2> {
    f.velocity(p).unwrap_or_else(|_| Vector::<2>::zeros())
}

/// A Markdown table of skill reports, with a closing line of totals.
pub fn summary_markdown(reports: &[SkillReport]) -> String {
    use crate::report::fmt;
    let mut out = String::from(
        "| shape | final loss | repro DTW/pt [% ext] | demo spread [% ext] | within spread | max end [% ext] | grid λmax [1/s] | grid ≥ 0 [%] | rollout ≥ 0 [%] | pair rate min [1/s] | pair growth | train [s] |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in reports {
        out.push_str(&format!(
            "| {} | {} | {:.2} | {:.2} | {} | {:.3} | {} | {:.1} | {:.1} | {} | {:.2} | {:.0} |\n",
            r.shape,
            fmt(r.final_loss),
            100.0 * r.mean_dtw_rel,
            100.0 * r.demo_spread,
            if r.reproduces_within_spread {
                "yes"
            } else {
                "no"
            },
            100.0 * r.max_end_rel,
            fmt(r.audit.grid_max),
            100.0 * r.audit.grid_fraction_non_negative,
            100.0 * r.audit.rollout_fraction_non_negative,
            fmt(r.audit.pair_rate_min),
            r.audit.pair_max_growth,
            r.train_seconds,
        ));
    }
    let within = reports
        .iter()
        .filter(|r| r.reproduces_within_spread)
        .count();
    let ends = reports.iter().filter(|r| r.max_end_rel <= 0.005).count();
    out.push_str(&format!(
        "\n{within} of {} shapes reproduce within the demonstrations' spread; {ends} end within 0.5 % of the extent from the goal.\n",
        reports.len()
    ));
    if reports.is_empty() {
        return out;
    }
    let grid: Vec<f64> = reports
        .iter()
        .map(|r| 100.0 * r.audit.grid_fraction_non_negative)
        .collect();
    let contractive: Vec<&str> = reports
        .iter()
        .filter(|r| r.audit.grid_fraction_non_negative == 0.0)
        .map(|r| r.shape.as_str())
        .collect();
    out.push_str(&format!(
        "The share of grid points with a non-negative symmetric-Jacobian eigenvalue is {} % (median {:.1} %); contractive on the whole grid: {}.\n",
        range_text(&grid, 1),
        crate::timing::median(&grid),
        if contractive.is_empty() {
            "none".to_string()
        } else {
            contractive.join(", ")
        }
    ));
    for fraction in [0.05, 0.01] {
        let epochs: Vec<f64> = reports
            .iter()
            .filter_map(|r| epochs_to_within(&r.loss_every_10_epochs, fraction))
            .map(|e| e as f64)
            .collect();
        if !epochs.is_empty() {
            out.push_str(&format!(
                "The mean loss per 10 epochs stays within {:.0} % of its final value after {} epochs (median {:.0}; {} shapes).\n",
                100.0 * fraction,
                range_text(&epochs, 0),
                crate::timing::median(&epochs),
                epochs.len()
            ));
        }
    }
    out
}

/// "min–max" of `values` with `decimals` decimals.
fn range_text(values: &[f64], decimals: usize) -> String {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    format!("{lo:.decimals$}–{hi:.decimals$}")
}

/// The epochs a run needed: the end of the first 10-epoch window after which every mean loss
/// (this one included) stays within `fraction` of the final one, from
/// [`SkillReport::loss_every_10_epochs`]. `None` for an empty history or a final loss that is
/// not positive and finite.
pub fn epochs_to_within(loss_every_10: &[f64], fraction: f64) -> Option<usize> {
    let last = *loss_every_10.last()?;
    if !(last.is_finite() && last > 0.0) {
        return None;
    }
    let tolerance = fraction * last;
    let outside = loss_every_10
        .iter()
        .rposition(|l| (l - last).abs().is_nan() || (l - last).abs() > tolerance);
    Some(10 * (outside.map_or(0, |i| i + 1) + 1))
}
