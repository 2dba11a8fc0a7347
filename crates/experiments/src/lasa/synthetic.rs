//! A synthetic dataset in LASA's file layout, for tests and for trying the pipeline without the
//! download: 30 `.mat` files with the real shapes' names, 7 demonstrations each, written by
//! `matrw` (compressed, as the real files are) and read back by the same parser.

use std::f64::consts::PI;
use std::path::Path;

use formats::lasa::{DEMOS_PER_SHAPE, SHAPES, parse_shape};
use matrw::{CellArray, MatFile, MatVariable, MatlabType, NumericArray, matvar};

use super::{LasaError, MANIFEST, io, sha256_hex};

/// Duration of every synthetic demonstration (s).
pub const SYNTHETIC_DURATION: f64 = 4.0;

/// Writes the synthetic dataset into `dir` (created if missing): `<shape>.mat` for the 30 names
/// and a `SHA256SUMS` manifest, so [`super::LasaDataset::open`] checks it like the real cache.
/// Each demonstration has `samples` samples (at least 2) over [`SYNTHETIC_DURATION`] seconds.
///
/// Shape `s`, demonstration `k` starts at radius `40 + 1.5 k` (dataset units, mm) in the
/// direction `2π s / 30 + 0.04 (k − 3)` and moves along
/// `p(τ) = h(τ) p₀ + a sin(ω π τ) (1 − τ)² n`, with `τ = t / T`, `h(τ) = 1 − 3τ² + 2τ³`
/// (from rest to rest; the sine term starts the motion), `n` the start's left normal, `a = 6 + (s mod 5)` and
/// `ω = 1 + (s mod 4)`; positions, velocities and accelerations are exact derivatives. Every
/// demonstration ends at the origin at rest, as LASA's do, and the seven of a shape differ by
/// a few millimetres and degrees at the start.
pub fn write_synthetic(dir: &Path, samples: usize) -> Result<(), LasaError> {
    if samples < 2 {
        return Err(LasaError::Io {
            path: dir.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("a synthetic demonstration needs at least 2 samples, not {samples}"),
            ),
        });
    }
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut manifest = String::new();
    for (s, name) in SHAPES.iter().enumerate() {
        let file = format!("{name}.mat");
        let path = dir.join(&file);
        // A staging file of its own (not a fixed name), so processes writing the same
        // dataset at once (tests run as separate processes) never rename each other's.
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".{file}."))
            .suffix(".partial")
            .tempfile_in(dir)
            .map_err(io(dir))?;
        let staging = tmp.path().to_path_buf();
        let staging_str = staging.to_str().ok_or_else(|| LasaError::Io {
            path: staging.clone(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidInput, "not UTF-8"),
        })?;
        matrw::save_matfile_v7(staging_str, shape_file(s, samples), true).map_err(|e| {
            LasaError::Malformed {
                path: staging.clone(),
                message: format!("cannot write the MAT file ({e:?})"),
            }
        })?;
        // matrw does not report every write error: read the file back through the parser.
        let bytes = std::fs::read(&staging).map_err(io(&staging))?;
        parse_shape(name, &bytes).map_err(|e| LasaError::from_format(e, &staging))?;
        tmp.persist(&path).map_err(|e| e.error).map_err(io(&path))?;
        manifest.push_str(&format!("{}  {file}\n", sha256_hex(&bytes)));
    }
    let manifest_path = dir.join(MANIFEST);
    crate::files::write_atomic(&manifest_path, manifest.as_bytes()).map_err(io(&manifest_path))
}

/// A real `rows × columns` matrix from column-major values.
fn matrix(rows: usize, values: Vec<f64>) -> MatVariable {
    let columns = values.len() / rows;
    let array = NumericArray::new(vec![rows, columns], MatlabType::from(values), None)
        .expect("the values fill the matrix");
    MatVariable::NumericArray(array)
}

fn shape_file(s: usize, samples: usize) -> MatFile {
    let demos: Vec<MatVariable> = (0..DEMOS_PER_SHAPE)
        .map(|k| {
            let (mut pos, mut vel, mut acc) = (vec![], vec![], vec![]);
            let mut t = Vec::with_capacity(samples);
            for i in 0..samples {
                let ti = SYNTHETIC_DURATION * i as f64 / (samples - 1) as f64;
                let [p, v, a] = demo_state(s, k, ti);
                t.push(ti);
                pos.extend(p);
                vel.extend(v);
                acc.extend(a);
            }
            matvar!({
                pos: matrix(2, pos),
                t: matrix(1, t),
                vel: matrix(2, vel),
                acc: matrix(2, acc),
            })
        })
        .collect();
    let demos = CellArray::new(vec![1, DEMOS_PER_SHAPE], demos).expect("seven cells");
    let mut file = MatFile::new();
    file.insert("demos", MatVariable::CellArray(demos));
    file.insert("dt", matvar!(SYNTHETIC_DURATION / (samples - 1) as f64));
    file
}

/// Position, velocity and acceleration of shape `s`, demonstration `k` at time `t`.
fn demo_state(s: usize, k: usize, t: f64) -> [[f64; 2]; 3] {
    let angle = 2.0 * PI * s as f64 / SHAPES.len() as f64 + 0.04 * (k as f64 - 3.0);
    let radius = 40.0 + 1.5 * k as f64;
    let start = [radius * angle.cos(), radius * angle.sin()];
    let normal = [-angle.sin(), angle.cos()];
    let (amp, omega) = (6.0 + (s % 5) as f64, (1 + s % 4) as f64 * PI);
    let tau = t / SYNTHETIC_DURATION;
    let scale = 1.0 / SYNTHETIC_DURATION;
    // h(τ) = 1 − 3τ² + 2τ³ and w(τ) = a sin(ωτ)(1 − τ)², with their τ-derivatives.
    let h = [
        1.0 - 3.0 * tau * tau + 2.0 * tau.powi(3),
        -6.0 * tau + 6.0 * tau * tau,
        -6.0 + 12.0 * tau,
    ];
    let (sn, cs, u) = ((omega * tau).sin(), (omega * tau).cos(), 1.0 - tau);
    let w = [
        amp * sn * u * u,
        amp * (omega * cs * u * u - 2.0 * sn * u),
        amp * (-omega * omega * sn * u * u - 4.0 * omega * cs * u + 2.0 * sn),
    ];
    std::array::from_fn(|d| {
        let f = scale.powi(d as i32);
        [
            f * (h[d] * start[0] + w[d] * normal[0]),
            f * (h[d] * start[1] + w[d] * normal[1]),
        ]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn velocities_and_accelerations_are_the_derivatives_of_the_positions() {
        let e = 1e-6;
        for (s, k, t) in [(0, 0, 0.3), (18, 6, 2.1), (29, 3, 3.7)] {
            let [p0, v0, a0] = demo_state(s, k, t);
            let [pp, vp, _] = demo_state(s, k, t + e);
            let [pm, vm, _] = demo_state(s, k, t - e);
            for d in 0..2 {
                assert!(
                    (v0[d] - (pp[d] - pm[d]) / (2.0 * e)).abs() < 1e-6,
                    "{s} {k} {t}"
                );
                assert!(
                    (a0[d] - (vp[d] - vm[d]) / (2.0 * e)).abs() < 1e-6,
                    "{s} {k} {t}"
                );
            }
            assert!(p0[0].hypot(p0[1]) < 60.0);
        }
        // To rest at the origin.
        let [p, v, _] = demo_state(7, 2, SYNTHETIC_DURATION);
        assert!(p.iter().chain(&v).all(|x| x.abs() < 1e-12), "{p:?} {v:?}");
    }
}
