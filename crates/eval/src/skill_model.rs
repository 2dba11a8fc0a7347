//! The flow skill's fit-or-load cache and the provenance every skill model file carries; the
//! Markdown and CSV reports of `cargo xtask train-skill` (the skill itself, its reproduction
//! and its audit are `scenario::skill`'s).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use scenario::skill::SkillData;
use sha2::{Digest, Sha256};
use skill_flow::FlowWeights;

/// Identifies a flow-skill training run: model format, trainer, config and the exact data.
pub fn flow_cache_key(data: &SkillData, config: &skill_flow::TrainConfig) -> String {
    let mut h = Sha256::new();
    h.update(
        format!(
            "sdt-skill-flow v{} trainer {} {:?} {}",
            crate::flow_file::VERSION,
            skill_flow::TRAINER_REVISION,
            config,
            data.name
        )
        .as_bytes(),
    );
    for d in &data.demos {
        for v in d.times().iter().chain(d.states().as_flat()) {
            h.update(v.to_le_bytes());
        }
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// The provenance a trained skill's model file records: cache key, shape, config, training
/// seconds, final loss and its parts, and the loss every 10 `unit`s (epochs or steps) under
/// `loss_every_10_<unit>`.
pub fn training_provenance(
    key: &str,
    shape: &str,
    config: &str,
    seconds: f64,
    history: &[f64],
    components: &str,
    unit: &str,
) -> BTreeMap<String, String> {
    let mut prov = BTreeMap::new();
    prov.insert("cache_key".into(), key.to_string());
    prov.insert("shape".into(), shape.to_string());
    prov.insert("train_config".into(), config.to_string());
    prov.insert("train_seconds".into(), format!("{seconds}"));
    prov.insert(
        "final_loss".into(),
        format!("{}", history.last().copied().unwrap_or(f64::NAN)),
    );
    prov.insert("final_components".into(), components.to_string());
    prov.insert(
        format!("loss_every_10_{unit}"),
        history
            .iter()
            .step_by(10)
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(" "),
    );
    prov
}

/// The provenance key a retrained model records when the cached one under its key could not
/// be read (the reason as its value), so that the command line can say so.
pub const REPLACED_UNREADABLE: &str = "replaced_unreadable_cache";

/// What a model cache directory holds for a cache key.
pub(crate) enum Cached<W> {
    /// A readable model with this key, and its provenance.
    Hit(W, BTreeMap<String, String>),
    /// Nothing there, or a model of another key (stale: retrained over).
    Absent,
    /// Files that claim this key, or cannot be told apart, but do not load: why.
    Unreadable(String),
}

/// Looks `key` up in `dir` with a model kind's `meta` (the provenance only) and `load` (the
/// whole model) readers.
pub(crate) fn look_up<W>(
    dir: &Path,
    key: &str,
    meta: impl Fn(&Path) -> Result<BTreeMap<String, String>, crate::model_file::ModelFileError>,
    load: impl Fn(&Path) -> Result<(W, BTreeMap<String, String>), crate::model_file::ModelFileError>,
) -> Cached<W> {
    if !dir.join("model.json").exists() {
        return Cached::Absent;
    }
    match meta(dir) {
        Ok(prov) if prov.get("cache_key").map(String::as_str) != Some(key) => Cached::Absent,
        Ok(_) => match load(dir) {
            Ok((w, prov)) => Cached::Hit(w, prov),
            Err(e) => Cached::Unreadable(e.to_string()),
        },
        Err(e) => Cached::Unreadable(e.to_string()),
    }
}

/// The trained flow weights: loaded from `dir` when its cache key matches, else trained and
/// saved there. Returns the weights, their provenance and whether they came from the cache.
pub fn train_or_load_flow(
    data: &SkillData,
    config: &skill_flow::TrainConfig,
    dir: &Path,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<(FlowWeights, BTreeMap<String, String>, bool)> {
    let key = flow_cache_key(data, config);
    let unreadable = match look_up(
        dir,
        &key,
        |d| crate::flow_file::load_meta(d).map(|m| m.provenance),
        |d| crate::flow_file::load(d).map(|(w, m)| (w, m.provenance)),
    ) {
        Cached::Hit(w, prov) => return Ok((w, prov, true)),
        Cached::Absent => None,
        Cached::Unreadable(why) => Some(why),
    };
    let start = Instant::now();
    let (w, rep) = skill_flow::train(&data.demos, config, progress)
        .with_context(|| format!("training the flow skill of {}", data.name))?;
    let secs = start.elapsed().as_secs_f64();
    let mut prov = training_provenance(
        &key,
        &data.name,
        &format!("{config:?}"),
        secs,
        &rep.loss_history,
        &format!("{:?}", rep.final_components),
        "steps",
    );
    prov.insert("steps".into(), rep.loss_history.len().to_string());
    if let Some(why) = unreadable {
        prov.insert(REPLACED_UNREADABLE.into(), why);
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    crate::flow_file::save(dir, &w, prov.clone())?;
    Ok((w, prov, false))
}
