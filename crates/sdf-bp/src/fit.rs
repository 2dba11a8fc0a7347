//! Least-squares fitting of the Bernstein weights with `faer`.

use faer::Mat;
use faer::linalg::solvers::SolveLstsq;
use fields::Vector;

use crate::error::BpError;
use crate::field::{BernsteinSdf, basis_row, check_box, check_n};

/// How to fit a [`BernsteinSdf`] to samples.
///
/// The solve minimises, in coordinates scaled by the box diagonal `L` (so the settings are
/// dimensionless),
/// `Σ wᵢ (Γ(xᵢ) − dᵢ)² / W + β² Σ wᵢ ‖∇Γ(xᵢ) − gᵢ‖² / W + λ ‖c / L‖²`
/// with surface weights `wᵢ = 1 + α exp(−(dᵢ / δ)²)` and `W = Σ wᵢ`, by a Householder QR
/// factorisation of the stacked, row-weighted system (no normal equations).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitConfig<const D: usize> {
    /// Basis functions per axis (paper: 8 for 2-D obstacles, 14 per robot link).
    pub n: usize,
    /// Lower corner of the box mapped to the unit cube.
    pub lower: Vector<D>,
    /// Upper corner of the box.
    pub upper: Vector<D>,
    /// Ridge weight `λ` (dimensionless; 0 disables it).
    pub ridge: f64,
    /// Extra weight `α` of samples at the surface.
    pub surface_weight: f64,
    /// Width `δ` of the surface weighting, in the samples' length unit.
    pub surface_band: f64,
    /// Weight `β` of the gradient rows (used only when gradients are given).
    pub gradient_weight: f64,
}

impl<const D: usize> FitConfig<D> {
    /// Defaults for a box: `λ = 1e-10`, `α = 10`, `δ = 5 %` of the box diagonal, `β = 0.1`.
    pub fn new(n: usize, lower: Vector<D>, upper: Vector<D>) -> Self {
        Self {
            n,
            lower,
            upper,
            ridge: 1e-10,
            surface_weight: 10.0,
            surface_band: 0.05 * (upper - lower).norm(),
            gradient_weight: 0.1,
        }
    }
}

/// Figures of a finished fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitStats {
    /// Rows of the stacked system (values, gradients, ridge).
    pub rows: usize,
    /// Unknowns, `n^D`.
    pub unknowns: usize,
    /// Root-mean-square value residual over the samples (unweighted, length unit).
    pub rms_value_residual: f64,
    /// Largest absolute value residual over the samples.
    pub max_value_residual: f64,
}

/// Fits the weights to distance samples (and, optionally, gradient samples at the same points).
///
/// Every sample must lie in the box; non-finite inputs are rejected. Fails if there are fewer
/// value samples than unknowns or the solve produces non-finite weights.
pub fn fit<const D: usize>(
    config: &FitConfig<D>,
    points: &[Vector<D>],
    distances: &[f64],
    gradients: Option<&[Vector<D>]>,
) -> Result<(BernsteinSdf<D>, FitStats), BpError> {
    check_n(config.n)?;
    let inv_size = check_box(&config.lower, &config.upper)?;
    let settings = [
        ("ridge", config.ridge),
        ("surface_weight", config.surface_weight),
        ("gradient_weight", config.gradient_weight),
    ];
    for (name, v) in settings {
        if !(v.is_finite() && v >= 0.0) {
            return Err(BpError::Config(format!(
                "{name} must be finite and ≥ 0, got {v}"
            )));
        }
    }
    if !(config.surface_band.is_finite() && config.surface_band > 0.0) {
        return Err(BpError::Config(format!(
            "surface_band must be finite and > 0, got {}",
            config.surface_band
        )));
    }
    let m = config.n.pow(D as u32);
    let count = points.len();
    if distances.len() != count || gradients.is_some_and(|g| g.len() != count) {
        return Err(BpError::Samples(format!(
            "{count} points but {} distances{}",
            distances.len(),
            gradients.map_or(String::new(), |g| format!(" and {} gradients", g.len()))
        )));
    }
    if count < m {
        return Err(BpError::Samples(format!(
            "{count} samples for {m} unknowns (need at least as many)"
        )));
    }
    let inside = |x: &Vector<D>| {
        (0..D).all(|k| x[k].is_finite() && x[k] >= config.lower[k] && x[k] <= config.upper[k])
    };
    for (index, (x, d)) in points.iter().zip(distances).enumerate() {
        let g_ok = gradients.is_none_or(|g| g[index].iter().all(|v| v.is_finite()));
        if !inside(x) || !d.is_finite() || !g_ok {
            return Err(BpError::SampleOutsideBox { index });
        }
    }

    let length = (config.upper - config.lower).norm();
    let weights: Vec<f64> = distances
        .iter()
        .map(|d| 1.0 + config.surface_weight * (-(d / config.surface_band).powi(2)).exp())
        .collect();
    let total: f64 = weights.iter().sum();
    let with_gradients = gradients.is_some() && config.gradient_weight > 0.0;
    let blocks = if with_gradients { 1 + D } else { 1 };
    let ridge_rows = if config.ridge > 0.0 { m } else { 0 };
    let rows = blocks * count + ridge_rows;

    let mut a = Mat::<f64>::zeros(rows, m);
    let mut b = Mat::<f64>::zeros(rows, 1);
    let mut row = vec![0.0; m];
    for (i, x) in points.iter().enumerate() {
        let s = (weights[i] / total).sqrt();
        basis_row(config.n, &config.lower, &inv_size, x, None, &mut row);
        for (j, v) in row.iter().enumerate() {
            a[(i, j)] = s * v / length;
        }
        b[(i, 0)] = s * distances[i] / length;
        if with_gradients {
            let g = &gradients.expect("checked above")[i];
            let sg = s * config.gradient_weight;
            for k in 0..D {
                basis_row(config.n, &config.lower, &inv_size, x, Some(k), &mut row);
                let r = (1 + k) * count + i;
                for (j, v) in row.iter().enumerate() {
                    a[(r, j)] = sg * v;
                }
                b[(r, 0)] = sg * g[k];
            }
        }
    }
    let sr = config.ridge.sqrt();
    for j in 0..ridge_rows {
        a[(blocks * count + j, j)] = sr / length;
    }
    let solution = a.qr().solve_lstsq(&b);
    let coefficients: Vec<f64> = (0..m).map(|j| solution[(j, 0)]).collect();
    if coefficients.iter().any(|c| !c.is_finite()) {
        return Err(BpError::Solve(
            "non-finite weights (the samples do not determine every basis function; add ridge)"
                .into(),
        ));
    }
    let field = BernsteinSdf::new(config.n, config.lower, config.upper, coefficients)?;
    let (mut sq, mut max) = (0.0f64, 0.0f64);
    for (x, d) in points.iter().zip(distances) {
        let r = (fields::DistanceField::distance(&field, x) - d).abs();
        sq += r * r;
        max = max.max(r);
    }
    Ok((
        field,
        FitStats {
            rows,
            unknowns: m,
            rms_value_residual: (sq / count as f64).sqrt(),
            max_value_residual: max,
        },
    ))
}
