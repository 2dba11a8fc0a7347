//! Learned distance-field files: `model.safetensors` (f64 tensors) beside `model.json` (format
//! `sdt-sdf`, version, kind, dimension, the kind's settings, the obstacle it was fitted to and
//! provenance). See `docs/model-files.md`.

use std::collections::BTreeMap;
use std::path::Path;

use fields::Vector;
use sdf_bp::BernsteinSdf;
use serde::{Deserialize, Serialize};

use crate::model_file::{ModelFileError, TensorFile, read_json, write_json, write_tensors};
use crate::obstacles::ObstacleDescription;

/// The format name of distance-field files.
pub const FORMAT: &str = "sdt-sdf";
/// The version this code writes and reads.
pub const VERSION: u32 = 1;

/// Settings of a Bernstein field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BernsteinMeta {
    /// Basis functions per axis.
    pub n: usize,
    /// Lower corner of the box.
    pub lower: Vec<f64>,
    /// Upper corner of the box.
    pub upper: Vec<f64>,
}

/// What kind of field a file holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum SdfModelKind {
    /// A Bernstein-polynomial field; tensor `weights` of shape `[n; dim]`.
    Bernstein(BernsteinMeta),
}

/// The JSON half of a distance-field file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SdfMeta {
    /// Always [`FORMAT`].
    pub format: String,
    /// Format version.
    pub version: u32,
    /// Input dimension (2 or 3).
    pub dim: usize,
    /// The kind and its settings.
    pub model: SdfModelKind,
    /// The obstacle the field was fitted to, if it is a benchmark obstacle.
    pub obstacle: Option<ObstacleDescription>,
    /// Free-form provenance (fit config, cache key), sorted.
    pub provenance: BTreeMap<String, String>,
}

/// A field read from a file, ready to evaluate.
#[derive(Debug, Clone, PartialEq)]
pub enum LoadedSdf {
    /// A 2-D Bernstein field.
    Bernstein2(BernsteinSdf<2>),
    /// A 3-D Bernstein field.
    Bernstein3(BernsteinSdf<3>),
}

impl LoadedSdf {
    /// Input dimension.
    pub fn dim(&self) -> usize {
        match self {
            Self::Bernstein2(_) => 2,
            Self::Bernstein3(_) => 3,
        }
    }
}

fn invalid(path: &Path, message: impl Into<String>) -> ModelFileError {
    ModelFileError::Invalid {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Writes a Bernstein field to `dir` (created if needed).
pub fn save_bernstein<const D: usize>(
    dir: &Path,
    field: &BernsteinSdf<D>,
    obstacle: Option<ObstacleDescription>,
    provenance: BTreeMap<String, String>,
) -> Result<(), ModelFileError> {
    std::fs::create_dir_all(dir).map_err(|source| ModelFileError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    write_tensors(
        &dir.join("model.safetensors"),
        &[(
            "weights".into(),
            vec![field.n(); D],
            field.weights().to_vec(),
        )],
    )?;
    let meta = SdfMeta {
        format: FORMAT.into(),
        version: VERSION,
        dim: D,
        model: SdfModelKind::Bernstein(BernsteinMeta {
            n: field.n(),
            lower: field.lower().iter().copied().collect(),
            upper: field.upper().iter().copied().collect(),
        }),
        obstacle,
        provenance,
    };
    write_json(&dir.join("model.json"), &meta)
}

/// Reads the description only.
pub fn load_meta(dir: &Path) -> Result<SdfMeta, ModelFileError> {
    read_json(&dir.join("model.json"), FORMAT, VERSION)
}

fn bernstein<const D: usize>(
    file: &TensorFile,
    meta: &BernsteinMeta,
    json: &Path,
) -> Result<BernsteinSdf<D>, ModelFileError> {
    if meta.lower.len() != D || meta.upper.len() != D {
        return Err(invalid(
            json,
            format!("the box corners must have {D} coordinates"),
        ));
    }
    let weights = file.read("weights", &vec![meta.n; D])?;
    if file.count()? != 1 {
        return Err(invalid(
            file.path(),
            "expected exactly one tensor, `weights`",
        ));
    }
    BernsteinSdf::new(
        meta.n,
        Vector::<D>::from_column_slice(&meta.lower),
        Vector::<D>::from_column_slice(&meta.upper),
        weights,
    )
    .map_err(|e| invalid(json, e.to_string()))
}

/// Reads a field from `dir`, checking format, version, kind, tensor names, dtypes and shapes.
pub fn load(dir: &Path) -> Result<(LoadedSdf, SdfMeta), ModelFileError> {
    let json = dir.join("model.json");
    let meta = load_meta(dir)?;
    let file = TensorFile::open(&dir.join("model.safetensors"))?;
    let field = match (&meta.model, meta.dim) {
        (SdfModelKind::Bernstein(b), 2) => LoadedSdf::Bernstein2(bernstein::<2>(&file, b, &json)?),
        (SdfModelKind::Bernstein(b), 3) => LoadedSdf::Bernstein3(bernstein::<3>(&file, b, &json)?),
        (_, d) => {
            return Err(invalid(
                &json,
                format!("dimension {d} is not supported (2 or 3)"),
            ));
        }
    };
    Ok((field, meta))
}
