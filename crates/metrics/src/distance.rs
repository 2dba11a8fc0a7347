//! Metrics on the sampled points alone: DTWD (58), classic DTW, path length, `D_min` (59), and
//! the velocity misalignment VM (32).

use fields::{DistanceField, Samples, Vector};

use crate::derivatives::{dot, norm};
use crate::{MetricError, check_finite, check_same_dim};

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

fn check_pair(a: &Samples, b: &Samples, what: &'static str) -> Result<(), MetricError> {
    check_same_dim(a, b)?;
    for (s, label) in [(a, "the first path"), (b, "the second path")] {
        if s.is_empty() {
            return Err(MetricError::TooShort {
                what,
                needed: 1,
                found: 0,
            });
        }
        check_finite(s, label)?;
    }
    Ok(())
}

/// DTWD as printed in (58): for every point of each path, the Euclidean distance to the nearest
/// point of the other path, summed over both paths. Zero exactly when the two point sets
/// coincide; it grows with the number of samples (it is a sum, not a mean).
pub fn dtwd(base: &Samples, modulated: &Samples) -> Result<f64, MetricError> {
    Ok(path_distances(base, modulated, "DTWD")?.dtwd)
}

/// Classic dynamic-time-warping distance: the smallest sum of Euclidean distances along a
/// monotone alignment of the two paths that matches first with first and last with last.
pub fn dtw(a: &Samples, b: &Samples) -> Result<f64, MetricError> {
    Ok(path_distances(a, b, "DTW")?.dtw)
}

/// [`dtw`] and [`dtwd`] of one pair of paths.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathDistances {
    /// Classic DTW ([`dtw`]).
    pub dtw: f64,
    /// DTWD (58) ([`dtwd`]).
    pub dtwd: f64,
}

/// [`dtw`] and [`dtwd`] from one pass over the pairwise distances: each distance is computed
/// once, a row at a time, and serves both (the values are the same as the two functions').
pub fn dtw_and_dtwd(a: &Samples, b: &Samples) -> Result<PathDistances, MetricError> {
    path_distances(a, b, "DTW and DTWD")
}

fn path_distances(
    a: &Samples,
    b: &Samples,
    what: &'static str,
) -> Result<PathDistances, MetricError> {
    check_pair(a, b, what)?;
    let m = b.len();
    let mut row = vec![0.0; m];
    // DTWD's parts: each point of b's distance to a; the sum of a's points' distances to b.
    let mut b_to_a = vec![f64::INFINITY; m];
    let mut a_to_b_sum = 0.0;
    // DTW's cost rows: previous[j + 1] is the best alignment of the rows so far ending at j.
    let mut previous = vec![f64::INFINITY; m + 1];
    let mut current = vec![f64::INFINITY; m + 1];
    previous[0] = 0.0;
    for p in a.iter() {
        for (d, q) in row.iter_mut().zip(b.iter()) {
            *d = distance(p, q);
        }
        let mut nearest = f64::INFINITY;
        for (&d, n) in row.iter().zip(&mut b_to_a) {
            nearest = nearest.min(d);
            *n = n.min(d);
        }
        a_to_b_sum += nearest;
        current[0] = f64::INFINITY;
        for (j, &d) in row.iter().enumerate() {
            let best = previous[j].min(previous[j + 1]).min(current[j]);
            current[j + 1] = d + best;
        }
        std::mem::swap(&mut previous, &mut current);
    }
    Ok(PathDistances {
        dtw: previous[m],
        dtwd: a_to_b_sum + b_to_a.iter().sum::<f64>(),
    })
}

/// Length of the polyline through the points (0 for fewer than two points).
pub fn path_length(path: &Samples) -> Result<f64, MetricError> {
    check_finite(path, "the path")?;
    let mut total = 0.0;
    let mut points = path.iter();
    if let Some(mut prev) = points.next() {
        for p in points {
            total += distance(prev, p);
            prev = p;
        }
    }
    Ok(total)
}

/// `D_min` (59): the smallest signed distance along the rollout, given the ground-truth
/// distance at each of its samples.
pub fn d_min(distances: &[f64]) -> Result<f64, MetricError> {
    if let Some(index) = distances.iter().position(|d| !d.is_finite()) {
        return Err(MetricError::NonFinite {
            what: "the distances",
            index,
        });
    }
    distances
        .iter()
        .copied()
        .reduce(f64::min)
        .ok_or(MetricError::TooShort {
            what: "D_min",
            needed: 1,
            found: 0,
        })
}

/// `D_min` (59) measured with a distance field (use the exact geometry, not a learned one).
pub fn d_min_field<const D: usize, F: DistanceField<D> + ?Sized>(
    states: &Samples,
    field: &F,
) -> Result<f64, MetricError> {
    if states.dim() != D {
        return Err(MetricError::DimensionMismatch {
            first: states.dim(),
            second: D,
        });
    }
    check_finite(states, "the states")?;
    let distances: Vec<f64> = states
        .iter()
        .map(|s| field.distance(&Vector::<D>::from_column_slice(s)))
        .collect();
    d_min(&distances)
}

/// Vector-field misalignment (32): the mean angle (radians) between the base velocity `f_c` and
/// the modulated velocity `f_m` at the samples of the modulated rollout.
///
/// Samples where either velocity is exactly zero (the goal) have no angle and are left out of
/// the mean; if no sample has one, the result is [`MetricError::NoDefinedSamples`].
pub fn vm(base_velocities: &Samples, modulated_velocities: &Samples) -> Result<f64, MetricError> {
    check_same_dim(base_velocities, modulated_velocities)?;
    if base_velocities.len() != modulated_velocities.len() {
        return Err(MetricError::LengthMismatch {
            first: base_velocities.len(),
            second: modulated_velocities.len(),
        });
    }
    check_finite(base_velocities, "f_c")?;
    check_finite(modulated_velocities, "f_m")?;
    let mut sum = 0.0;
    let mut count = 0usize;
    for (fc, fm) in base_velocities.iter().zip(modulated_velocities.iter()) {
        let (nc, nm) = (norm(fc), norm(fm));
        if nc > 0.0 && nm > 0.0 {
            let cos = (dot(fc, fm) / nc / nm).clamp(-1.0, 1.0);
            sum += cos.acos();
            count += 1;
        }
    }
    if count == 0 {
        return Err(MetricError::NoDefinedSamples {
            what: "VM",
            reason: "every sample has a zero velocity",
        });
    }
    Ok(sum / count as f64)
}
