//! The contraction audit (docs/method.md §5, not in the paper): does the *implemented* field
//! contract? It reports the largest eigenvalue of the symmetric part of the field's Jacobian
//! on a grid and along rollouts, and how fast pairs of nearby rollouts approach each other.

use fields::{Matrix, Trajectory, Vector, VectorField};

use crate::MetricError;

/// Largest eigenvalue of `(J + Jᵀ)/2`: negative everywhere ⇔ contraction in the identity metric.
pub fn max_symmetric_eigenvalue<const D: usize>(j: &Matrix<D>) -> f64 {
    let sym = (j + j.transpose()) * 0.5;
    if D == 2 {
        let (a, b, c) = (sym[(0, 0)], sym[(0, 1)], sym[(1, 1)]);
        return 0.5 * (a + c) + (0.25 * (a - c) * (a - c) + b * b).sqrt();
    }
    nalgebra::DMatrix::from_column_slice(D, D, sym.as_slice())
        .symmetric_eigenvalues()
        .max()
}

/// Largest eigenvalue of the symmetric part of the generalised Jacobian
/// `F = (Θ̇ + Θ Df) Θ⁻¹` of a field with Jacobian `df` in the metric `ΘᵀΘ` (`Θ̇` the derivative
/// of `Θ` along the field): at most `−c` ⇔ contraction at rate `c` in that metric there.
/// `None` if `Θ` is singular.
pub fn generalised_max_eigenvalue<const D: usize>(
    theta: &Matrix<D>,
    theta_dot: &Matrix<D>,
    df: &Matrix<D>,
) -> Option<f64>
where
    nalgebra::Const<D>: nalgebra::DimMin<nalgebra::Const<D>, Output = nalgebra::Const<D>>,
{
    // F Θ = Θ̇ + Θ Df, so Fᵀ = Θ⁻ᵀ (Θ̇ + Θ Df)ᵀ: one LU solve with Θᵀ.
    let rhs = (theta_dot + theta * df).transpose();
    let ft = theta.transpose().lu().solve(&rhs)?;
    let f = ft.transpose();
    f.iter()
        .all(|v| v.is_finite())
        .then(|| max_symmetric_eigenvalue(&f))
}

/// Eigenvalue statistics over a set of states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EigenStats {
    /// Number of states evaluated.
    pub points: usize,
    /// Largest value found.
    pub max: f64,
    /// Mean value.
    pub mean: f64,
    /// Fraction of states where the value is `≥ 0` (not contracting there).
    pub fraction_non_negative: f64,
}

/// Largest symmetric-Jacobian eigenvalue of `field` at each state of `states`, summarised.
pub fn eigen_stats<const D: usize, F: VectorField<D> + ?Sized>(
    field: &F,
    states: impl IntoIterator<Item = Vector<D>>,
) -> Result<EigenStats, MetricError> {
    let (mut n, mut max, mut sum, mut non_neg) = (0usize, f64::NEG_INFINITY, 0.0, 0usize);
    for x in states {
        let j = field.jacobian(&x).map_err(|_| MetricError::NonFinite {
            what: "the field's Jacobian",
            index: n,
        })?;
        let e = max_symmetric_eigenvalue(&j);
        if !e.is_finite() {
            return Err(MetricError::NonFinite {
                what: "the symmetric-Jacobian eigenvalue",
                index: n,
            });
        }
        n += 1;
        max = max.max(e);
        sum += e;
        non_neg += usize::from(e >= 0.0);
    }
    if n == 0 {
        return Err(MetricError::TooShort {
            what: "the contraction audit",
            needed: 1,
            found: 0,
        });
    }
    Ok(EigenStats {
        points: n,
        max,
        mean: sum / n as f64,
        fraction_non_negative: non_neg as f64 / n as f64,
    })
}

/// A regular grid of `per_axis^D` points over the box `[lo, hi]`.
pub fn grid<const D: usize>(lo: &Vector<D>, hi: &Vector<D>, per_axis: usize) -> Vec<Vector<D>> {
    let per_axis = per_axis.max(1);
    let total = per_axis.pow(D as u32);
    (0..total)
        .map(|mut k| {
            let mut p = Vector::<D>::zeros();
            for d in 0..D {
                let i = k % per_axis;
                k /= per_axis;
                let u = if per_axis == 1 {
                    0.5
                } else {
                    i as f64 / (per_axis - 1) as f64
                };
                p[d] = lo[d] + u * (hi[d] - lo[d]);
            }
            p
        })
        .collect()
}

/// How a pair of rollouts started close together evolves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairConvergence {
    /// `−ln(d(T)/d(0))/T`: the average exponential rate at which the pair approaches (per time
    /// unit of the trajectories); positive when they converge.
    pub rate: f64,
    /// `max_t d(t)/d(0)`: above 1 when the pair moved apart at some point.
    pub max_growth: f64,
}

/// Convergence of two rollouts sampled at the same times.
pub fn pair_convergence(a: &Trajectory, b: &Trajectory) -> Result<PairConvergence, MetricError> {
    if a.dim() != b.dim() {
        return Err(MetricError::DimensionMismatch {
            first: a.dim(),
            second: b.dim(),
        });
    }
    if a.len() != b.len() {
        return Err(MetricError::LengthMismatch {
            first: a.len(),
            second: b.len(),
        });
    }
    if a.len() < 2 {
        return Err(MetricError::TooShort {
            what: "pair convergence",
            needed: 2,
            found: a.len(),
        });
    }
    let dist = |i: usize| -> f64 {
        a.states()
            .get(i)
            .iter()
            .zip(b.states().get(i))
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt()
    };
    let d0 = dist(0);
    if d0 == 0.0 {
        return Err(MetricError::NoDefinedSamples {
            what: "pair convergence",
            reason: "the two rollouts start at the same state",
        });
    }
    let n = a.len();
    let max_growth = (0..n).map(|i| dist(i) / d0).fold(0.0, f64::max);
    let dt = a.times()[n - 1] - a.times()[0];
    // A pair that has merged to rounding has converged at least this fast.
    let end = dist(n - 1).max(d0 * 1e-300);
    Ok(PairConvergence {
        rate: -(end / d0).ln() / dt,
        max_growth,
    })
}
