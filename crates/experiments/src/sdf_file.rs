//! Learned distance-field files: `model.safetensors` (f64 tensors) beside `model.json` (format
//! `sdt-sdf`, version, kind, dimension, the kind's settings, the obstacle it was fitted to and
//! provenance). See `docs/model-files.md`.

use std::collections::BTreeMap;
use std::path::Path;

use fields::Vector;
use scenario::obstacles::ObstacleDescription;
use sdf_bp::BernsteinSdf;
use sdf_mlp::{Activation, Dense, MlpSdf, MlpWeights};
use serde::{Deserialize, Serialize};

use crate::model_file::{
    ModelFileError, TensorFile, layer_tensors, read_json, read_layers, write_json, write_tensors,
};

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
    /// A network field; tensors `layer{i}.weight` `[rows, cols]` and `layer{i}.bias` `[rows]`.
    Mlp(MlpMeta),
}

/// Settings of a network field: `Γ(x) = scale · N((x − offset) / scale)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MlpMeta {
    /// Hidden widths.
    pub hidden: Vec<usize>,
    /// `relu` or `softplus`.
    pub activation: String,
    /// Softplus sharpness (absent for ReLU).
    pub beta: Option<f64>,
    /// Input offset.
    pub offset: Vec<f64>,
    /// Length scale.
    pub scale: f64,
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
    /// A 2-D network field.
    Mlp2(MlpSdf<2>),
    /// A 3-D network field.
    Mlp3(MlpSdf<3>),
}

impl LoadedSdf {
    /// Input dimension.
    pub fn dim(&self) -> usize {
        match self {
            Self::Bernstein2(_) | Self::Mlp2(_) => 2,
            Self::Bernstein3(_) | Self::Mlp3(_) => 3,
        }
    }
}

fn invalid(path: &Path, message: impl Into<String>) -> ModelFileError {
    ModelFileError::Invalid {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Creates `dir` and writes the tensors and the description of a field.
fn write_model(
    dir: &Path,
    tensors: &[(String, Vec<usize>, Vec<f64>)],
    dim: usize,
    model: SdfModelKind,
    obstacle: Option<ObstacleDescription>,
    provenance: BTreeMap<String, String>,
) -> Result<(), ModelFileError> {
    std::fs::create_dir_all(dir).map_err(|source| ModelFileError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    write_tensors(&dir.join("model.safetensors"), tensors)?;
    let meta = SdfMeta {
        format: FORMAT.into(),
        version: VERSION,
        dim,
        model,
        obstacle,
        provenance,
    };
    write_json(&dir.join("model.json"), &meta)
}

/// Writes a Bernstein field to `dir` (created if needed).
pub fn save_bernstein<const D: usize>(
    dir: &Path,
    field: &BernsteinSdf<D>,
    obstacle: Option<ObstacleDescription>,
    provenance: BTreeMap<String, String>,
) -> Result<(), ModelFileError> {
    let tensors = [(
        "weights".to_string(),
        vec![field.n(); D],
        field.weights().to_vec(),
    )];
    let model = SdfModelKind::Bernstein(BernsteinMeta {
        n: field.n(),
        lower: field.lower().iter().copied().collect(),
        upper: field.upper().iter().copied().collect(),
    });
    write_model(dir, &tensors, D, model, obstacle, provenance)
}

/// Writes a network field to `dir` (created if needed).
pub fn save_mlp(
    dir: &Path,
    weights: &MlpWeights,
    obstacle: Option<ObstacleDescription>,
    provenance: BTreeMap<String, String>,
) -> Result<(), ModelFileError> {
    let tensors = layer_tensors(
        weights
            .layers
            .iter()
            .map(|l| (l.rows, l.cols, l.weight.as_slice(), l.bias.as_slice())),
    );
    let (activation, beta) = match weights.activation {
        Activation::Relu => ("relu", None),
        Activation::Softplus { beta } => ("softplus", Some(beta)),
    };
    let model = SdfModelKind::Mlp(MlpMeta {
        hidden: weights.hidden(),
        activation: activation.into(),
        beta,
        offset: weights.offset.clone(),
        scale: weights.scale,
    });
    write_model(dir, &tensors, weights.dim, model, obstacle, provenance)
}

fn mlp_weights(
    file: &TensorFile,
    meta: &MlpMeta,
    dim: usize,
    json: &Path,
) -> Result<MlpWeights, ModelFileError> {
    let activation = match (meta.activation.as_str(), meta.beta) {
        ("relu", None) => Activation::Relu,
        ("softplus", Some(beta)) => Activation::Softplus { beta },
        (a, b) => {
            return Err(invalid(
                json,
                format!("activation `{a}` with beta {b:?} (expected relu, or softplus with beta)"),
            ));
        }
    };
    let mut sizes = vec![dim];
    sizes.extend(&meta.hidden);
    sizes.push(1);
    let layers: Vec<Dense> = read_layers(file, &sizes)?
        .into_iter()
        .map(|(rows, cols, weight, bias)| Dense {
            rows,
            cols,
            weight,
            bias,
        })
        .collect();
    if file.count()? != 2 * layers.len() {
        return Err(invalid(
            file.path(),
            format!(
                "expected exactly {} tensors for hidden layers {:?}",
                2 * layers.len(),
                meta.hidden
            ),
        ));
    }
    let weights = MlpWeights {
        dim,
        layers,
        activation,
        offset: meta.offset.clone(),
        scale: meta.scale,
    };
    weights
        .validate()
        .map_err(|e| invalid(json, e.to_string()))?;
    Ok(weights)
}

/// Reads a network's weights of any input dimension from `dir` (a field over other inputs
/// than a point's, such as the configuration-space distance field's features), with the same
/// checks as [`load`].
pub fn load_mlp_weights(dir: &Path) -> Result<(MlpWeights, SdfMeta), ModelFileError> {
    let json = dir.join("model.json");
    let meta = load_meta(dir)?;
    let SdfModelKind::Mlp(m) = &meta.model else {
        return Err(invalid(&json, "the model is not a network"));
    };
    let file = TensorFile::open(&dir.join("model.safetensors"))?;
    let weights = mlp_weights(&file, m, meta.dim, &json)?;
    Ok((weights, meta))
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
        (SdfModelKind::Mlp(m), d @ (2 | 3)) => {
            let w = mlp_weights(&file, m, d, &json)?;
            let bad = |e: sdf_mlp::MlpError| invalid(&json, e.to_string());
            if d == 2 {
                LoadedSdf::Mlp2(MlpSdf::new(w).map_err(bad)?)
            } else {
                LoadedSdf::Mlp3(MlpSdf::new(w).map_err(bad)?)
            }
        }
        (_, d) => {
            return Err(invalid(
                &json,
                format!("dimension {d} is not supported (2 or 3)"),
            ));
        }
    };
    Ok((field, meta))
}
