//! Finite-difference velocity and acceleration along a trajectory, and the metrics built on
//! them: curvature (30), RFC (31) and MJ (60).

use fields::{Samples, Trajectory};

use crate::MetricError;

/// Velocity and acceleration at every sample of `trajectory`, as `(τ̇, τ̈)`.
///
/// At sample `i` both are the derivatives, evaluated at `t_i`, of the quadratic through the
/// samples `i−1, i, i+1` (at the ends, through the three nearest samples). This is second-order
/// accurate for the velocity on uneven time stamps and exact for paths quadratic in time.
/// Needs at least 3 samples.
pub fn derivatives(trajectory: &Trajectory) -> Result<(Samples, Samples), MetricError> {
    let n = trajectory.len();
    if n < 3 {
        return Err(MetricError::TooShort {
            what: "finite-difference derivatives",
            needed: 3,
            found: n,
        });
    }
    let t = trajectory.times();
    let x = trajectory.states();
    let dim = x.dim();
    let mut vel = Vec::with_capacity(n * dim);
    let mut acc = Vec::with_capacity(n * dim);
    for i in 0..n {
        let j = i.saturating_sub(1).min(n - 3);
        let (t0, t1, t2) = (t[j], t[j + 1], t[j + 2]);
        let s = t[i];
        let (d0, d1, d2) = (
            (t0 - t1) * (t0 - t2),
            (t1 - t0) * (t1 - t2),
            (t2 - t0) * (t2 - t1),
        );
        let w1 = [
            ((s - t1) + (s - t2)) / d0,
            ((s - t0) + (s - t2)) / d1,
            ((s - t0) + (s - t1)) / d2,
        ];
        let w2 = [2.0 / d0, 2.0 / d1, 2.0 / d2];
        let (p0, p1, p2) = (x.get(j), x.get(j + 1), x.get(j + 2));
        // The weights of each stencil sum to zero, so combine differences from the middle
        // sample: exact for constant paths and free of cancellation at large offsets.
        for c in 0..dim {
            let (a, b) = (p0[c] - p1[c], p2[c] - p1[c]);
            vel.push(w1[0] * a + w1[2] * b);
            acc.push(w2[0] * a + w2[2] * b);
        }
    }
    let as_samples = |data| {
        Samples::from_flat(dim, data).map_err(|_| MetricError::TooShort {
            what: "finite-difference derivatives",
            needed: 3,
            found: n,
        })
    };
    Ok((as_samples(vel)?, as_samples(acc)?))
}

/// How curvature treats samples where the trajectory (almost) stops.
///
/// Curvature `‖τ̈ × τ̇‖/‖τ̇‖³` is undefined at zero speed and dominated by rounding where the
/// speed is tiny (the slow tail near a skill's goal). Samples whose speed is not above
/// `min_speed_fraction` times the trajectory's mean speed (path length over duration) are
/// excluded; a trajectory that does not move at all has no defined curvature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvatureConfig {
    /// Relative speed floor in `[0, 1)`; the default is `0.1` (see `docs/decisions/0002-curvature-speed-floor.md`).
    pub min_speed_fraction: f64,
}

impl Default for CurvatureConfig {
    fn default() -> Self {
        Self {
            min_speed_fraction: 0.1,
        }
    }
}

/// `‖a × v‖` in any dimension (exact cross product in 2-D and 3-D, Lagrange's identity above).
fn cross_norm(a: &[f64], v: &[f64]) -> f64 {
    match a.len() {
        2 => (a[0] * v[1] - a[1] * v[0]).abs(),
        3 => {
            let c = [
                a[1] * v[2] - a[2] * v[1],
                a[2] * v[0] - a[0] * v[2],
                a[0] * v[1] - a[1] * v[0],
            ];
            norm(&c)
        }
        _ => {
            let (aa, vv) = (dot(a, a), dot(v, v));
            let av = dot(a, v);
            (aa * vv - av * av).max(0.0).sqrt()
        }
    }
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub(crate) fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// Curvature (30) at every sample, `None` where the speed is below the floor.
pub fn curvature(
    trajectory: &Trajectory,
    config: &CurvatureConfig,
) -> Result<Vec<Option<f64>>, MetricError> {
    if !(0.0..1.0).contains(&config.min_speed_fraction) {
        return Err(MetricError::InvalidConfig(
            "min_speed_fraction must be in [0, 1)",
        ));
    }
    let (vel, acc) = derivatives(trajectory)?;
    let mean_speed = crate::path_length(trajectory.states())? / trajectory.duration();
    let floor = config.min_speed_fraction * mean_speed;
    Ok(vel
        .iter()
        .zip(acc.iter())
        .map(|(v, a)| {
            let speed = norm(v);
            (mean_speed > 0.0 && speed > floor).then(|| cross_norm(a, v) / speed.powi(3))
        })
        .collect())
}

/// The largest curvature along the trajectory (over samples above the speed floor).
pub fn max_curvature(
    trajectory: &Trajectory,
    config: &CurvatureConfig,
) -> Result<f64, MetricError> {
    curvature(trajectory, config)?
        .into_iter()
        .flatten()
        .filter(|k| k.is_finite())
        .reduce(f64::max)
        .ok_or(MetricError::NoDefinedSamples {
            what: "curvature",
            reason: "every sample is below the speed floor",
        })
}

/// Relative flow curvature (31): `|max κ_base − max κ_m|`.
pub fn rfc(
    base: &Trajectory,
    modulated: &Trajectory,
    config: &CurvatureConfig,
) -> Result<f64, MetricError> {
    if base.dim() != modulated.dim() {
        return Err(MetricError::DimensionMismatch {
            first: base.dim(),
            second: modulated.dim(),
        });
    }
    Ok((max_curvature(base, config)? - max_curvature(modulated, config)?).abs())
}

/// The largest acceleration norm `max ‖τ̈‖` along the trajectory.
pub fn max_acceleration(trajectory: &Trajectory) -> Result<f64, MetricError> {
    let (_, acc) = derivatives(trajectory)?;
    Ok(acc.iter().map(norm).fold(0.0, f64::max))
}

/// Modulation jerk (60) as printed: `|max ‖τ̈_base‖ − max ‖τ̈_m‖|` (second derivatives).
pub fn mj(base: &Trajectory, modulated: &Trajectory) -> Result<f64, MetricError> {
    if base.dim() != modulated.dim() {
        return Err(MetricError::DimensionMismatch {
            first: base.dim(),
            second: modulated.dim(),
        });
    }
    Ok((max_acceleration(base)? - max_acceleration(modulated)?).abs())
}
