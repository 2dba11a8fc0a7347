//! The flow skill's fit-or-load cache and the provenance every skill model file carries; the
//! Markdown and CSV reports of `cargo xtask train-skill` (the skill itself, its reproduction
//! and its audit are `scenario::skill`'s).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use scenario::skill::SkillData;
use skill_flow::FlowWeights;

use crate::cache::{Cached, KeyHasher};
use crate::model_file::ModelFileError;

/// Identifies a flow-skill training run: model format, trainer, config and the exact data.
pub fn flow_cache_key(data: &SkillData, config: &skill_flow::TrainConfig) -> String {
    let mut key = KeyHasher::new(&format!(
        "sdt-skill-flow v{} trainer {} {:?} {}",
        crate::flow_file::VERSION,
        skill_flow::TRAINER_REVISION,
        config,
        data.name
    ));
    for d in &data.demos {
        key = key.floats(d.times().iter().chain(d.states().as_flat()));
    }
    key.hex()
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

/// A skill model's weights and provenance, as a model file holds them.
pub(crate) type Model<W> = (W, BTreeMap<String, String>);

/// The skill model of `key` in the cache entry `dir` (the model files of either kind, read by
/// `load`, or by `meta` for the provenance alone), or else trained by `train` and saved by
/// `save`: [`crate::cache::fit_or_load`] with `model.json` (which records the key) as the marker.
/// A model trained over an unreadable one records why under [`REPLACED_UNREADABLE`].
/// Returns the weights, their provenance and whether they came from the cache.
pub(crate) fn train_or_load_model<W>(
    dir: &Path,
    key: &str,
    load: impl Fn(&Path) -> Result<Model<W>, ModelFileError>,
    meta: impl Fn(&Path) -> Result<BTreeMap<String, String>, ModelFileError>,
    train: impl FnOnce() -> Result<Model<W>>,
    save: impl FnOnce(&Path, &W, BTreeMap<String, String>) -> Result<(), ModelFileError>,
) -> Result<(W, BTreeMap<String, String>, bool)> {
    let look_up = |dir: &Path| {
        if !dir.join("model.json").exists() {
            return Cached::Absent;
        }
        // One read of the whole model on a hit; the provenance alone only when it fails.
        match load(dir) {
            Ok((w, prov)) if prov.get("cache_key").map(String::as_str) == Some(key) => {
                Cached::Hit((w, prov))
            }
            Ok(_) => Cached::Absent,
            Err(e) => match meta(dir) {
                Ok(prov) if prov.get("cache_key").map(String::as_str) != Some(key) => {
                    Cached::Absent
                }
                _ => Cached::Unreadable(e.to_string()),
            },
        }
    };
    let fit = |why: Option<&str>| {
        let (w, mut prov) = train()?;
        if let Some(why) = why {
            prov.insert(REPLACED_UNREADABLE.into(), why.to_string());
        }
        Ok((w, prov))
    };
    let store = |stage: &Path, (w, prov): &Model<W>| {
        save(stage, w, prov.clone()).map_err(anyhow::Error::from)
    };
    let fetched = crate::cache::fit_or_load(dir, "model.json", look_up, fit, store)?;
    let (w, prov) = fetched.value;
    Ok((w, prov, fetched.cached))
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
    train_or_load_model(
        dir,
        &key,
        |d| crate::flow_file::load(d).map(|(w, m)| (w, m.provenance)),
        |d| crate::flow_file::load_meta(d).map(|m| m.provenance),
        || {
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
            Ok((w, prov))
        },
        crate::flow_file::save,
    )
}
