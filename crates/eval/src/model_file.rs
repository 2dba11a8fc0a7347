//! NCDS model files: `model.safetensors` (the tensors, f64) beside `model.json` (format name
//! and version, shapes, normalisation, quadrature, training config, cache key). See
//! `docs/model-files.md`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ncds::{Layer, NcdsWeights, Normalisation};
use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use serde::{Deserialize, Serialize};

/// The format name written into every model file.
pub const FORMAT: &str = "sdt-ncds";
/// The format version this code writes and reads.
pub const VERSION: u32 = 1;

/// Why a model file could not be written or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelFileError {
    /// Reading or writing failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not a model file this code can read.
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// The JSON half of a model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelMeta {
    /// Always [`FORMAT`].
    pub format: String,
    /// Format version.
    pub version: u32,
    /// State dimension.
    pub dim: usize,
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    /// Gauss–Legendre nodes.
    pub quadrature_nodes: usize,
    /// Lower bound of ε.
    pub eps_floor: f64,
    /// Goal (physical units).
    pub goal: Vec<f64>,
    /// Length scale.
    pub scale: f64,
    /// Time scale (s per normalised time unit).
    pub time_scale: f64,
    /// Free-form provenance (training config, data, cache key), sorted.
    pub provenance: BTreeMap<String, String>,
}

fn invalid(path: &Path, message: impl Into<String>) -> ModelFileError {
    ModelFileError::Invalid {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn to_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Writes `dir/model.safetensors` and `dir/model.json` (each atomically).
pub fn save(
    dir: &Path,
    weights: &NcdsWeights,
    provenance: BTreeMap<String, String>,
) -> Result<(), ModelFileError> {
    let mut tensors: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    for (i, l) in weights.layers.iter().enumerate() {
        tensors.push((
            format!("layer{i}.weight"),
            vec![l.rows, l.cols],
            to_bytes(&l.weight),
        ));
        tensors.push((format!("layer{i}.bias"), vec![l.rows], to_bytes(&l.bias)));
    }
    tensors.push((
        "eps_raw".into(),
        vec![weights.dim],
        to_bytes(&weights.eps_raw),
    ));
    let st_path = dir.join("model.safetensors");
    let views = tensors
        .iter()
        .map(|(name, shape, data)| {
            TensorView::new(Dtype::F64, shape.clone(), data).map(|v| (name.clone(), v))
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| invalid(&st_path, format!("cannot build tensors: {e}")))?;
    let bytes = safetensors::serialize(views, None)
        .map_err(|e| invalid(&st_path, format!("cannot serialise: {e}")))?;
    crate::files::write_atomic(&st_path, &bytes).map_err(|source| ModelFileError::Io {
        path: st_path.clone(),
        source,
    })?;
    let n = &weights.normalisation;
    let meta = ModelMeta {
        format: FORMAT.into(),
        version: VERSION,
        dim: weights.dim,
        hidden: weights.hidden(),
        quadrature_nodes: weights.quadrature_nodes,
        eps_floor: weights.eps_floor,
        goal: n.goal.clone(),
        scale: n.scale,
        time_scale: n.time_scale,
        provenance,
    };
    let json_path = dir.join("model.json");
    let text =
        serde_json::to_string_pretty(&meta).map_err(|e| invalid(&json_path, e.to_string()))?;
    crate::files::write_atomic(&json_path, text.as_bytes()).map_err(|source| ModelFileError::Io {
        path: json_path,
        source,
    })
}

/// Reads the metadata only (for cache checks).
pub fn load_meta(dir: &Path) -> Result<ModelMeta, ModelFileError> {
    let path = dir.join("model.json");
    let text = std::fs::read_to_string(&path).map_err(|source| ModelFileError::Io {
        path: path.clone(),
        source,
    })?;
    let meta: ModelMeta = serde_json::from_str(&text)
        .map_err(|e| invalid(&path, format!("not a model description: {e}")))?;
    if meta.format != FORMAT {
        return Err(invalid(
            &path,
            format!("format is `{}`, expected `{FORMAT}`", meta.format),
        ));
    }
    if meta.version != VERSION {
        return Err(invalid(
            &path,
            format!(
                "format version {} is not supported (this build reads version {VERSION})",
                meta.version
            ),
        ));
    }
    Ok(meta)
}

/// Reads a model from `dir`, checking format, version, every tensor's presence, dtype and
/// shape; the result is validated as a network.
pub fn load(dir: &Path) -> Result<(NcdsWeights, ModelMeta), ModelFileError> {
    let meta = load_meta(dir)?;
    let path = dir.join("model.safetensors");
    let bytes = std::fs::read(&path).map_err(|source| ModelFileError::Io {
        path: path.clone(),
        source,
    })?;
    let st = SafeTensors::deserialize(&bytes)
        .map_err(|e| invalid(&path, format!("not a safetensors file: {e}")))?;
    let read = |name: &str, shape: &[usize]| -> Result<Vec<f64>, ModelFileError> {
        let t = st
            .tensor(name)
            .map_err(|_| invalid(&path, format!("missing tensor `{name}`")))?;
        if t.dtype() != Dtype::F64 {
            return Err(invalid(
                &path,
                format!("tensor `{name}` is {:?}, expected F64", t.dtype()),
            ));
        }
        if t.shape() != shape {
            return Err(invalid(
                &path,
                format!(
                    "tensor `{name}` has shape {:?}, expected {shape:?}",
                    t.shape()
                ),
            ));
        }
        Ok(t.data()
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect())
    };
    let mut sizes = vec![meta.dim];
    sizes.extend(&meta.hidden);
    sizes.push(meta.dim * meta.dim);
    let mut layers = Vec::with_capacity(sizes.len() - 1);
    for i in 0..sizes.len() - 1 {
        let (rows, cols) = (sizes[i + 1], sizes[i]);
        layers.push(Layer {
            rows,
            cols,
            weight: read(&format!("layer{i}.weight"), &[rows, cols])?,
            bias: read(&format!("layer{i}.bias"), &[rows])?,
        });
    }
    let eps_raw = read("eps_raw", &[meta.dim])?;
    let expected = 2 * layers.len() + 1;
    if st.names().len() != expected {
        return Err(invalid(
            &path,
            format!(
                "{} tensors, expected {expected} for hidden layers {:?}",
                st.names().len(),
                meta.hidden
            ),
        ));
    }
    let weights = NcdsWeights {
        dim: meta.dim,
        layers,
        eps_raw,
        eps_floor: meta.eps_floor,
        quadrature_nodes: meta.quadrature_nodes,
        normalisation: Normalisation {
            goal: meta.goal.clone(),
            scale: meta.scale,
            time_scale: meta.time_scale,
        },
    };
    weights
        .validate()
        .map_err(|e| invalid(&path, e.to_string()))?;
    Ok((weights, meta))
}
