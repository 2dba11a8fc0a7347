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

/// Writes named f64 tensors as one safetensors file (atomically).
pub(crate) fn write_tensors(
    path: &Path,
    tensors: &[(String, Vec<usize>, Vec<f64>)],
) -> Result<(), ModelFileError> {
    let bytes: Vec<Vec<u8>> = tensors
        .iter()
        .map(|(_, _, v)| v.iter().flat_map(|x| x.to_le_bytes()).collect())
        .collect();
    let views = tensors
        .iter()
        .zip(&bytes)
        .map(|((name, shape, _), data)| {
            TensorView::new(Dtype::F64, shape.clone(), data).map(|v| (name.clone(), v))
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| invalid(path, format!("cannot build tensors: {e}")))?;
    let out = safetensors::serialize(views, None)
        .map_err(|e| invalid(path, format!("cannot serialise: {e}")))?;
    crate::files::write_atomic(path, &out).map_err(|source| ModelFileError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// One dense layer as stored: `(rows, cols, row-major weight, bias)`.
pub(crate) type StoredLayer = (usize, usize, Vec<f64>, Vec<f64>);

/// The tensors `layer{i}.weight` `[rows, cols]` and `layer{i}.bias` `[rows]` of dense layers.
pub(crate) fn layer_tensors<'a>(
    layers: impl Iterator<Item = (usize, usize, &'a [f64], &'a [f64])>,
) -> Vec<(String, Vec<usize>, Vec<f64>)> {
    let mut tensors = Vec::new();
    for (i, (rows, cols, weight, bias)) in layers.enumerate() {
        tensors.push((
            format!("layer{i}.weight"),
            vec![rows, cols],
            weight.to_vec(),
        ));
        tensors.push((format!("layer{i}.bias"), vec![rows], bias.to_vec()));
    }
    tensors
}

/// Reads the dense layers of widths `sizes` (input first), checking every tensor's shape.
pub(crate) fn read_layers(
    file: &TensorFile,
    sizes: &[usize],
) -> Result<Vec<StoredLayer>, ModelFileError> {
    sizes
        .windows(2)
        .enumerate()
        .map(|(i, w)| {
            let (cols, rows) = (w[0], w[1]);
            Ok((
                rows,
                cols,
                file.read(&format!("layer{i}.weight"), &[rows, cols])?,
                file.read(&format!("layer{i}.bias"), &[rows])?,
            ))
        })
        .collect()
}

/// Writes a JSON description (atomically).
pub(crate) fn write_json<T: Serialize>(path: &Path, meta: &T) -> Result<(), ModelFileError> {
    let text = serde_json::to_string_pretty(meta).map_err(|e| invalid(path, e.to_string()))?;
    crate::files::write_atomic(path, text.as_bytes()).map_err(|source| ModelFileError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads a JSON description and checks its format name and version.
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    format: &str,
    version: u32,
) -> Result<T, ModelFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| ModelFileError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let head: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| invalid(path, format!("not a model description (invalid JSON): {e}")))?;
    let found = head.get("format").and_then(|f| f.as_str()).unwrap_or("");
    if found != format {
        return Err(invalid(
            path,
            format!("format is `{found}`, expected `{format}`"),
        ));
    }
    let v = head.get("version").and_then(|v| v.as_u64());
    if v != Some(u64::from(version)) {
        return Err(invalid(
            path,
            format!(
                "format version {} is not supported (this build reads version {version})",
                v.map_or("(missing)".to_string(), |v| v.to_string())
            ),
        ));
    }
    serde_json::from_value(head).map_err(|e| invalid(path, format!("not a model description: {e}")))
}

/// The tensors of a safetensors file, read with name, dtype and shape checks.
pub(crate) struct TensorFile {
    path: PathBuf,
    bytes: Vec<u8>,
}

impl TensorFile {
    /// Reads the file (its structure is checked by [`Self::read`] and [`Self::count`]).
    pub(crate) fn open(path: &Path) -> Result<Self, ModelFileError> {
        let bytes = std::fs::read(path).map_err(|source| ModelFileError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let file = Self {
            path: path.to_path_buf(),
            bytes,
        };
        file.parse()?;
        Ok(file)
    }

    fn parse(&self) -> Result<SafeTensors<'_>, ModelFileError> {
        SafeTensors::deserialize(&self.bytes)
            .map_err(|e| invalid(&self.path, format!("not a safetensors file: {e}")))
    }

    /// Number of tensors in the file.
    pub(crate) fn count(&self) -> Result<usize, ModelFileError> {
        Ok(self.parse()?.names().len())
    }

    /// The f64 tensor `name`, which must have exactly `shape` and finite entries.
    pub(crate) fn read(&self, name: &str, shape: &[usize]) -> Result<Vec<f64>, ModelFileError> {
        let st = self.parse()?;
        let t = st
            .tensor(name)
            .map_err(|_| invalid(&self.path, format!("missing tensor `{name}`")))?;
        if t.dtype() != Dtype::F64 {
            return Err(invalid(
                &self.path,
                format!("tensor `{name}` is {:?}, expected F64", t.dtype()),
            ));
        }
        if t.shape() != shape {
            return Err(invalid(
                &self.path,
                format!(
                    "tensor `{name}` has shape {:?}, expected {shape:?}",
                    t.shape()
                ),
            ));
        }
        let values: Vec<f64> = t
            .data()
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect();
        // Every model's weights are finite: say which entry of which tensor is not, here, in
        // the file that holds it.
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(invalid(
                &self.path,
                format!(
                    "tensor `{name}` entry {i} is {}, not a finite number",
                    values[i]
                ),
            ));
        }
        Ok(values)
    }

    /// The file's path.
    pub(crate) fn path(&self) -> &Path {
        &self.path
    }
}

/// Writes `dir/model.safetensors` and `dir/model.json` (each atomically).
pub fn save(
    dir: &Path,
    weights: &NcdsWeights,
    provenance: BTreeMap<String, String>,
) -> Result<(), ModelFileError> {
    let mut tensors = layer_tensors(
        weights
            .layers
            .iter()
            .map(|l| (l.rows, l.cols, l.weight.as_slice(), l.bias.as_slice())),
    );
    tensors.push(("eps_raw".into(), vec![weights.dim], weights.eps_raw.clone()));
    let st_path = dir.join("model.safetensors");
    write_tensors(&st_path, &tensors)?;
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
    write_json(&dir.join("model.json"), &meta)
}

/// Reads the metadata only (for cache checks).
pub fn load_meta(dir: &Path) -> Result<ModelMeta, ModelFileError> {
    read_json(&dir.join("model.json"), FORMAT, VERSION)
}

/// Reads a model from `dir`, checking format, version, every tensor's presence, dtype and
/// shape; the result is validated as a network.
pub fn load(dir: &Path) -> Result<(NcdsWeights, ModelMeta), ModelFileError> {
    let meta = load_meta(dir)?;
    let file = TensorFile::open(&dir.join("model.safetensors"))?;
    let mut sizes = vec![meta.dim];
    sizes.extend(&meta.hidden);
    sizes.push(meta.dim * meta.dim);
    let layers: Vec<Layer> = read_layers(&file, &sizes)?
        .into_iter()
        .map(|(rows, cols, weight, bias)| Layer {
            rows,
            cols,
            weight,
            bias,
        })
        .collect();
    let eps_raw = file.read("eps_raw", &[meta.dim])?;
    let expected = 2 * layers.len() + 1;
    if file.count()? != expected {
        return Err(invalid(
            file.path(),
            format!(
                "{} tensors, expected {expected} for hidden layers {:?}",
                file.count()?,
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
        .map_err(|e| invalid(file.path(), e.to_string()))?;
    Ok((weights, meta))
}
