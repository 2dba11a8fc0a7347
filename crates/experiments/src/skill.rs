//! Learning a LASA skill end to end: train (or reuse a cached model), reproduce every
//! demonstration from its start, score the reproductions against the demonstrations' own
//! spread, and audit the contraction of the learned field.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use fields::{ContractiveSystem, IntegrateConfig, OdeSolver, Rk4ThreeEighths, Trajectory, Vector};
use formats::lasa::Shape;
use metrics::contraction;
use ncds::{Ncds, TrainConfig};
use reports::skill::{SkillReport, audit_from};
use scenario::skill::{demo_spread, extent};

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
    data_cache_key(&scenario::skill::SkillData::from_shape(shape), config)
}

/// [`cache_key`] of any skill's data (a LASA shape's gives the same key, so its cached
/// models stay valid): the name, the config and every demonstration's times and states.
pub fn data_cache_key(data: &scenario::skill::SkillData, config: &TrainConfig) -> String {
    let mut key = crate::cache::KeyHasher::new(&format!(
        "sdt-ncds v{} trainer {} {:?} {}",
        crate::model_file::VERSION,
        ncds::TRAINER_REVISION,
        config,
        data.name
    ));
    for t in &data.demos {
        key = key.floats(t.times().iter().chain(t.states().as_flat()));
    }
    key.hex()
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
    train_or_load_data(
        &scenario::skill::SkillData::from_shape(shape),
        train,
        dir,
        progress,
    )
}

/// [`train_or_load`] for any skill's data, of any dimension (a dishwasher skill in joint
/// space).
pub fn train_or_load_data(
    data: &scenario::skill::SkillData,
    train: &TrainConfig,
    dir: &Path,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<(ncds::NcdsWeights, BTreeMap<String, String>, bool)> {
    let key = data_cache_key(data, train);
    crate::skill_model::train_or_load_model(
        dir,
        &key,
        |d| crate::model_file::load(d).map(|(w, m)| (w, m.provenance)),
        |d| crate::model_file::load_meta(d).map(|m| m.provenance),
        || {
            let start = Instant::now();
            let (w, rep) = ncds::train(&data.demos, train, progress)
                .with_context(|| format!("training {}", data.name))?;
            let secs = start.elapsed().as_secs_f64();
            let mut prov = crate::skill_model::training_provenance(
                &key,
                &data.name,
                &format!("{train:?}"),
                secs,
                &rep.loss_history,
                &format!("{:?}", rep.final_components),
                "epochs",
            );
            prov.insert("epochs".into(), rep.loss_history.len().to_string());
            Ok((w, prov))
        },
        crate::model_file::save,
    )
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
