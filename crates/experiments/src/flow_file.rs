//! Flow-skill model files: `model.safetensors` (every coupling layer's conditioner, f64)
//! beside `model.json` (format name and version, dimension, width, `s_max`, rate,
//! normalisation, each layer's coordinate split, provenance). See `docs/model-files.md`.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use skill_flow::{CouplingLayer, FlowWeights, Normalisation};

use crate::model_file::{ModelFileError, TensorFile, read_json, write_json, write_tensors};

/// The format name written into every flow-skill model file.
pub const FORMAT: &str = "sdt-skill-flow";
/// The format version this code writes and reads.
pub const VERSION: u32 = 1;

/// One layer's coordinate split as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoredSplit {
    /// Coordinates that pass unchanged.
    pub fixed: Vec<usize>,
    /// Coordinates that are scaled and shifted.
    pub moved: Vec<usize>,
}

/// The JSON half of a flow-skill model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlowMeta {
    /// Always [`FORMAT`].
    pub format: String,
    /// Format version.
    pub version: u32,
    /// State dimension.
    pub dim: usize,
    /// Conditioner width.
    pub hidden: usize,
    /// Bound of the log-scales.
    pub s_max: f64,
    /// Latent rate per normalised time unit.
    pub rate: f64,
    /// Latent cruise speed.
    pub speed: f64,
    /// Latent braking radius.
    pub core: f64,
    /// Goal (physical units).
    pub goal: Vec<f64>,
    /// Length scale.
    pub scale: f64,
    /// Time scale (s per normalised time unit).
    pub time_scale: f64,
    /// The layers' coordinate splits, in order.
    pub layers: Vec<StoredSplit>,
    /// Free-form provenance (training config, cache key, loss history), sorted.
    pub provenance: BTreeMap<String, String>,
}

/// Writes `dir/model.safetensors` and `dir/model.json` (each atomically).
pub fn save(
    dir: &Path,
    weights: &FlowWeights,
    provenance: BTreeMap<String, String>,
) -> Result<(), ModelFileError> {
    let h = weights.hidden;
    let mut tensors = Vec::new();
    for (i, l) in weights.layers.iter().enumerate() {
        let (a, b) = (l.fixed.len(), l.moved.len());
        for (name, shape, v) in [
            ("w1", vec![h, a], &l.w1),
            ("b1", vec![h], &l.b1),
            ("ws", vec![b, h], &l.ws),
            ("bs", vec![b], &l.bs),
            ("wt", vec![b, h], &l.wt),
            ("bt", vec![b], &l.bt),
        ] {
            tensors.push((format!("layer{i}.{name}"), shape, v.clone()));
        }
    }
    write_tensors(&dir.join("model.safetensors"), &tensors)?;
    let n = &weights.normalisation;
    let meta = FlowMeta {
        format: FORMAT.into(),
        version: VERSION,
        dim: weights.dim,
        hidden: h,
        s_max: weights.s_max,
        rate: weights.rate,
        speed: weights.speed,
        core: weights.core,
        goal: n.goal.clone(),
        scale: n.scale,
        time_scale: n.time_scale,
        layers: weights
            .layers
            .iter()
            .map(|l| StoredSplit {
                fixed: l.fixed.clone(),
                moved: l.moved.clone(),
            })
            .collect(),
        provenance,
    };
    write_json(&dir.join("model.json"), &meta)
}

/// Reads the metadata only (for cache checks).
pub fn load_meta(dir: &Path) -> Result<FlowMeta, ModelFileError> {
    read_json(&dir.join("model.json"), FORMAT, VERSION)
}

/// Reads a model from `dir`, checking format, version and every tensor's presence and shape;
/// the result is validated as a flow skill.
pub fn load(dir: &Path) -> Result<(FlowWeights, FlowMeta), ModelFileError> {
    let meta = load_meta(dir)?;
    let file = TensorFile::open(&dir.join("model.safetensors"))?;
    let h = meta.hidden;
    let mut layers = Vec::with_capacity(meta.layers.len());
    for (i, split) in meta.layers.iter().enumerate() {
        let (a, b) = (split.fixed.len(), split.moved.len());
        let read = |name: &str, shape: &[usize]| file.read(&format!("layer{i}.{name}"), shape);
        layers.push(CouplingLayer {
            fixed: split.fixed.clone(),
            moved: split.moved.clone(),
            w1: read("w1", &[h, a])?,
            b1: read("b1", &[h])?,
            ws: read("ws", &[b, h])?,
            bs: read("bs", &[b])?,
            wt: read("wt", &[b, h])?,
            bt: read("bt", &[b])?,
        });
    }
    let expected = 6 * layers.len();
    if file.count()? != expected {
        return Err(ModelFileError::Invalid {
            path: file.path().to_path_buf(),
            message: format!(
                "{} tensors, expected {expected} for {} layers",
                file.count()?,
                layers.len()
            ),
        });
    }
    let weights = FlowWeights {
        dim: meta.dim,
        hidden: h,
        s_max: meta.s_max,
        layers,
        rate: meta.rate,
        speed: meta.speed,
        core: meta.core,
        normalisation: Normalisation {
            goal: meta.goal.clone(),
            scale: meta.scale,
            time_scale: meta.time_scale,
        },
    };
    weights.validate().map_err(|e| ModelFileError::Invalid {
        path: file.path().to_path_buf(),
        message: e.to_string(),
    })?;
    Ok((weights, meta))
}

#[cfg(test)]
mod tests {
    use super::*;
    use skill_flow::Architecture;

    #[test]
    fn round_trip_is_exact_and_damage_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let norm = Normalisation {
            goal: vec![0.1, -0.2, 0.3],
            scale: 2.0,
            time_scale: 0.5,
        };
        let arch = Architecture {
            layers: 4,
            hidden: 5,
            head_std: 0.4,
            ..Architecture::default()
        };
        let w = FlowWeights::initial(
            3,
            &arch,
            skill_flow::LatentField {
                rate: 1.7,
                speed: 0.9,
                core: 0.2,
            },
            norm,
            9,
        )
        .unwrap();
        let mut prov = BTreeMap::new();
        prov.insert("cache_key".to_string(), "abc".to_string());
        save(dir.path(), &w, prov.clone()).unwrap();
        let (back, meta) = load(dir.path()).unwrap();
        assert_eq!(back, w);
        assert_eq!(meta.provenance, prov);
        // A model of another format is refused by name.
        let json = dir.path().join("model.json");
        let text = std::fs::read_to_string(&json).unwrap();
        std::fs::write(&json, text.replace(FORMAT, "sdt-ncds")).unwrap();
        let err = load(dir.path()).unwrap_err().to_string();
        assert!(err.contains("model.json"), "{err}");
        std::fs::write(&json, &text).unwrap();
        // A layer whose split does not match the tensors is refused.
        let mut value: serde_json::Value = serde_json::from_str(&text).unwrap();
        value["layers"][0]["moved"] = serde_json::json!([0, 1, 2]);
        std::fs::write(&json, value.to_string()).unwrap();
        assert!(load(dir.path()).is_err());
        // A missing tensor is named.
        std::fs::write(&json, &text).unwrap();
        let mut fewer = w.clone();
        fewer.layers.pop();
        save(dir.path(), &fewer, prov.clone()).unwrap();
        std::fs::write(&json, &text).unwrap();
        let err = load(dir.path()).unwrap_err().to_string();
        assert!(err.contains("layer3"), "{err}");
    }
}
