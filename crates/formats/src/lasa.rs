//! The LASA handwriting dataset's data: the 30 shapes' names and the typed demonstrations read
//! from the bytes of one of its `.mat` files. Obtaining the files is the experiments' business.

use fields::{Samples, Trajectory, TrajectoryError};

/// The 30 shapes, spelled as the dataset spells them (26 single-pattern, 4 multi-modal).
pub const SHAPES: [&str; 30] = [
    "Angle",
    "BendedLine",
    "CShape",
    "DoubleBendedLine",
    "GShape",
    "heee",
    "JShape",
    "JShape_2",
    "Khamesh",
    "Leaf_1",
    "Leaf_2",
    "Line",
    "LShape",
    "NShape",
    "PShape",
    "RShape",
    "Saeghe",
    "Sharpc",
    "Sine",
    "Snake",
    "Spoon",
    "Sshape",
    "Trapezoid",
    "Worm",
    "WShape",
    "Zshape",
    "Multi_Models_1",
    "Multi_Models_2",
    "Multi_Models_3",
    "Multi_Models_4",
];

/// Demonstrations per shape.
pub const DEMOS_PER_SHAPE: usize = 7;

/// Why a name or the bytes of a `.mat` file are not a LASA shape.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LasaFormatError {
    /// The shape name is not one of the 30.
    #[error("unknown LASA shape `{name}`; the shapes are: {}", SHAPES.join(", "))]
    UnknownShape {
        /// The name asked for.
        name: String,
    },
    /// The bytes are truncated, corrupted or do not have LASA's layout.
    #[error("not a valid LASA file: {message}")]
    Malformed {
        /// What is wrong.
        message: String,
    },
}

/// One demonstration: positions (mm) with recorded velocities (mm/s) at their time stamps
/// (s), and the recorded accelerations.
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstration {
    /// Positions and velocities.
    pub trajectory: Trajectory,
    /// Recorded accelerations, one per sample.
    pub accelerations: Samples,
}

/// A LASA shape: its demonstrations and the dataset's mean time step.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    /// The dataset's spelling of the name.
    pub name: &'static str,
    /// Mean time step across the demonstrations (s).
    pub dt: f64,
    /// The 7 demonstrations.
    pub demos: Vec<Demonstration>,
}

/// The dataset's spelling of `name`, matched case-insensitively.
pub fn resolve_name(name: &str) -> Result<&'static str, LasaFormatError> {
    SHAPES
        .iter()
        .copied()
        .find(|s| s.eq_ignore_ascii_case(name.trim()))
        .ok_or_else(|| LasaFormatError::UnknownShape {
            name: name.to_string(),
        })
}

/// Parses the bytes of one LASA `.mat` file.
pub fn parse_shape(name: &'static str, bytes: &[u8]) -> Result<Shape, LasaFormatError> {
    let malformed = |message: String| LasaFormatError::Malformed { message };
    // matrw reports most corruption as errors; guard against a panic on hostile input too.
    let parsed = std::panic::catch_unwind(|| matrw::load_matfile_from_u8(bytes));
    let mat = match parsed {
        Ok(Ok(mat)) => mat,
        Ok(Err(e)) => return Err(malformed(format!("cannot parse the MAT file ({e:?})"))),
        Err(_) => return Err(malformed("the MAT parser failed on this file".into())),
    };
    let names: Vec<String> = mat.iter().map(|(k, _)| k.clone()).collect();
    if !names.iter().any(|n| n == "demos") || !names.iter().any(|n| n == "dt") {
        return Err(malformed(format!(
            "expected variables `demos` and `dt`, found {names:?}"
        )));
    }
    let dt = mat["dt"]
        .to_f64()
        .filter(|d| d.is_finite() && *d > 0.0)
        .ok_or_else(|| malformed("`dt` is not a positive scalar".into()))?;
    let demos_var = &mat["demos"];
    let count = demos_var.dim().iter().product::<usize>();
    if count != DEMOS_PER_SHAPE {
        return Err(malformed(format!(
            "expected {DEMOS_PER_SHAPE} demonstrations, found {count}"
        )));
    }
    let mut demos = Vec::with_capacity(count);
    for k in 0..count {
        let demo = &demos_var[k];
        let fields = demo.fieldnames().unwrap_or_default();
        let get = |field: &str, rows: usize| -> Result<(usize, Vec<f64>), LasaFormatError> {
            if !fields.iter().any(|f| f == field) {
                return Err(malformed(format!("demo {k} has no field `{field}`")));
            }
            let var = &demo[field];
            let dim = var.dim();
            let data = var
                .to_vec_f64()
                .ok_or_else(|| malformed(format!("demo {k}: `{field}` is not a real matrix")))?;
            if dim.len() != 2 || dim[0] != rows || data.len() != dim[0] * dim[1] {
                return Err(malformed(format!(
                    "demo {k}: `{field}` has shape {dim:?}, expected {rows} × N"
                )));
            }
            Ok((dim[1], data))
        };
        let (n, pos) = get("pos", 2)?;
        let (nt, times) = get("t", 1)?;
        let (nv, vel) = get("vel", 2)?;
        let (na, acc) = get("acc", 2)?;
        if nt != n || nv != n || na != n || n < 2 {
            return Err(malformed(format!(
                "demo {k}: pos, t, vel and acc have {n}, {nt}, {nv} and {na} samples"
            )));
        }
        let traj_err = |e: TrajectoryError| malformed(format!("demo {k}: {e}"));
        let trajectory = Trajectory::new(times, Samples::from_flat(2, pos).map_err(traj_err)?)
            .and_then(|t| t.with_velocities(Samples::from_flat(2, vel)?))
            .map_err(traj_err)?;
        let accelerations = Samples::from_flat(2, acc).map_err(traj_err)?;
        if let Some(i) = accelerations.first_non_finite() {
            return Err(malformed(format!(
                "demo {k}: non-finite acceleration at sample {i}"
            )));
        }
        demos.push(Demonstration {
            trajectory,
            accelerations,
        });
    }
    Ok(Shape { name, dt, demos })
}
