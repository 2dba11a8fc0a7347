//! Sequences of vectors and time-stamped trajectories with a dimension chosen at run time, so
//! the same type carries LASA demonstrations (2-D), joint-space rollouts (7-D) and user CSVs.

use crate::Vector;

/// A sequence of vectors of one dimension, stored flat (sample after sample).
#[derive(Debug, Clone, PartialEq)]
pub struct Samples {
    dim: usize,
    data: Vec<f64>,
}

impl Samples {
    /// An empty sequence of `dim`-vectors.
    pub fn new(dim: usize) -> Result<Self, TrajectoryError> {
        if dim == 0 {
            return Err(TrajectoryError::ZeroDimension);
        }
        Ok(Self {
            dim,
            data: Vec::new(),
        })
    }

    /// A sequence from flat data (`data.len()` must be a multiple of `dim`).
    pub fn from_flat(dim: usize, data: Vec<f64>) -> Result<Self, TrajectoryError> {
        if dim == 0 {
            return Err(TrajectoryError::ZeroDimension);
        }
        if !data.len().is_multiple_of(dim) {
            return Err(TrajectoryError::DimensionMismatch {
                expected: dim,
                found: data.len() % dim,
            });
        }
        Ok(Self { dim, data })
    }

    /// A sequence from fixed-size vectors.
    pub fn from_vectors<const D: usize>(vectors: &[Vector<D>]) -> Result<Self, TrajectoryError> {
        let mut s = Self::new(D)?;
        s.data.reserve(D * vectors.len());
        for v in vectors {
            s.data.extend_from_slice(v.as_slice());
        }
        Ok(s)
    }

    /// Appends one vector.
    pub fn push(&mut self, v: &[f64]) -> Result<(), TrajectoryError> {
        if v.len() != self.dim {
            return Err(TrajectoryError::DimensionMismatch {
                expected: self.dim,
                found: v.len(),
            });
        }
        self.data.extend_from_slice(v);
        Ok(())
    }

    /// The dimension of each vector.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The number of vectors.
    pub fn len(&self) -> usize {
        self.data.len() / self.dim
    }

    /// Whether there are no vectors.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Vector `i` as a slice (panics if `i >= len`, like slice indexing).
    pub fn get(&self, i: usize) -> &[f64] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// Vector `i` as a fixed-size vector, if `D` is the dimension and `i` is in range.
    pub fn vector<const D: usize>(&self, i: usize) -> Option<Vector<D>> {
        (D == self.dim && i < self.len()).then(|| Vector::<D>::from_column_slice(self.get(i)))
    }

    /// The vectors as slices, in order.
    pub fn iter(&self) -> std::slice::ChunksExact<'_, f64> {
        self.data.chunks_exact(self.dim)
    }

    /// The flat data.
    pub fn as_flat(&self) -> &[f64] {
        &self.data
    }

    /// Index of the first sample with a non-finite component, if any.
    pub fn first_non_finite(&self) -> Option<usize> {
        self.iter().position(|v| v.iter().any(|c| !c.is_finite()))
    }
}

/// A time-stamped sequence of states, optionally with the velocity at each state.
///
/// Invariants (checked by every constructor): times are finite and strictly increasing, states
/// and velocities are finite, and all series have one sample per time stamp.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    times: Vec<f64>,
    states: Samples,
    velocities: Option<Samples>,
}

impl Trajectory {
    /// A trajectory from times and states.
    pub fn new(times: Vec<f64>, states: Samples) -> Result<Self, TrajectoryError> {
        check_times(&times)?;
        check_series(&times, &states, "states")?;
        Ok(Self {
            times,
            states,
            velocities: None,
        })
    }

    /// An empty trajectory of `dim`-states, to be filled with [`Trajectory::push`].
    pub fn empty(dim: usize, with_velocities: bool) -> Result<Self, TrajectoryError> {
        Ok(Self {
            times: Vec::new(),
            states: Samples::new(dim)?,
            velocities: if with_velocities {
                Some(Samples::new(dim)?)
            } else {
                None
            },
        })
    }

    /// A trajectory of fixed-size states sampled at `times`.
    pub fn from_vectors<const D: usize>(
        times: Vec<f64>,
        states: &[Vector<D>],
    ) -> Result<Self, TrajectoryError> {
        Self::new(times, Samples::from_vectors(states)?)
    }

    /// A trajectory with states at `t0, t0 + dt, …`.
    pub fn uniform(t0: f64, dt: f64, states: Samples) -> Result<Self, TrajectoryError> {
        let times = (0..states.len()).map(|i| t0 + dt * i as f64).collect();
        Self::new(times, states)
    }

    /// Attaches the velocity at each state (same dimension and length as the states).
    pub fn with_velocities(mut self, velocities: Samples) -> Result<Self, TrajectoryError> {
        if velocities.dim() != self.states.dim() {
            return Err(TrajectoryError::DimensionMismatch {
                expected: self.states.dim(),
                found: velocities.dim(),
            });
        }
        check_series(&self.times, &velocities, "velocities")?;
        self.velocities = Some(velocities);
        Ok(self)
    }

    /// Appends a sample; `velocity` must be given exactly when the trajectory carries velocities.
    pub fn push(
        &mut self,
        t: f64,
        state: &[f64],
        velocity: Option<&[f64]>,
    ) -> Result<(), TrajectoryError> {
        let index = self.times.len();
        if !t.is_finite() {
            return Err(TrajectoryError::NonFinite {
                what: "time",
                index,
            });
        }
        if let Some(&previous) = self.times.last()
            && t <= previous
        {
            return Err(TrajectoryError::TimeNotIncreasing {
                index,
                previous,
                current: t,
            });
        }
        if state.iter().any(|v| !v.is_finite()) {
            return Err(TrajectoryError::NonFinite {
                what: "states",
                index,
            });
        }
        if state.len() != self.states.dim() {
            return Err(TrajectoryError::DimensionMismatch {
                expected: self.states.dim(),
                found: state.len(),
            });
        }
        match (&mut self.velocities, velocity) {
            (Some(vs), Some(v)) => {
                if v.iter().any(|c| !c.is_finite()) {
                    return Err(TrajectoryError::NonFinite {
                        what: "velocities",
                        index,
                    });
                }
                vs.push(v)?;
            }
            (None, None) => {}
            (Some(_), None) | (None, Some(_)) => {
                return Err(TrajectoryError::LengthMismatch {
                    times: index + 1,
                    samples: index,
                    what: "velocities",
                });
            }
        }
        self.states.push(state)?;
        self.times.push(t);
        Ok(())
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// State dimension.
    pub fn dim(&self) -> usize {
        self.states.dim()
    }

    /// Time stamps.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// States.
    pub fn states(&self) -> &Samples {
        &self.states
    }

    /// Velocities, if the trajectory carries them.
    pub fn velocities(&self) -> Option<&Samples> {
        self.velocities.as_ref()
    }

    /// Time from the first to the last sample (0 for fewer than two samples).
    pub fn duration(&self) -> f64 {
        match (self.times.first(), self.times.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// The trajectory linearly interpolated (in time) at `n ≥ 2` equally spaced times from the
    /// first to the last time stamp; velocities, if present, are interpolated the same way.
    pub fn resample(&self, n: usize) -> Result<Self, TrajectoryError> {
        if self.len() < 2 || n < 2 {
            return Err(TrajectoryError::TooShort {
                what: "resampling",
                needed: 2,
                found: self.len().min(n),
            });
        }
        let (t0, t1) = (self.times[0], self.times[self.len() - 1]);
        let times: Vec<f64> = (0..n)
            .map(|i| {
                if i == n - 1 {
                    t1
                } else {
                    t0 + (t1 - t0) * i as f64 / (n - 1) as f64
                }
            })
            .collect();
        let interpolate = |series: &Samples| -> Result<Samples, TrajectoryError> {
            let dim = series.dim();
            let mut out = Vec::with_capacity(n * dim);
            let mut k = 0;
            for &t in &times {
                while k + 2 < self.len() && self.times[k + 1] < t {
                    k += 1;
                }
                let (ta, tb) = (self.times[k], self.times[k + 1]);
                let w = ((t - ta) / (tb - ta)).clamp(0.0, 1.0);
                let (a, b) = (series.get(k), series.get(k + 1));
                out.extend(a.iter().zip(b).map(|(a, b)| a + w * (b - a)));
            }
            Samples::from_flat(dim, out)
        };
        let mut resampled = Self::new(times.clone(), interpolate(&self.states)?)?;
        if let Some(v) = &self.velocities {
            resampled = resampled.with_velocities(interpolate(v)?)?;
        }
        Ok(resampled)
    }
}

fn check_times(times: &[f64]) -> Result<(), TrajectoryError> {
    for (index, &t) in times.iter().enumerate() {
        if !t.is_finite() {
            return Err(TrajectoryError::NonFinite {
                what: "time",
                index,
            });
        }
        if index > 0 && t <= times[index - 1] {
            return Err(TrajectoryError::TimeNotIncreasing {
                index,
                previous: times[index - 1],
                current: t,
            });
        }
    }
    Ok(())
}

fn check_series(
    times: &[f64],
    series: &Samples,
    what: &'static str,
) -> Result<(), TrajectoryError> {
    if series.len() != times.len() {
        return Err(TrajectoryError::LengthMismatch {
            times: times.len(),
            samples: series.len(),
            what,
        });
    }
    if let Some(index) = series.first_non_finite() {
        return Err(TrajectoryError::NonFinite { what, index });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: usize) -> Trajectory {
        let times: Vec<f64> = (0..n).map(|i| (i as f64).powi(2)).collect();
        let flat = times.iter().flat_map(|&t| [2.0 * t + 1.0, -t]).collect();
        Trajectory::new(times, Samples::from_flat(2, flat).unwrap()).unwrap()
    }

    #[test]
    fn constructors_reject_bad_data() {
        let s = Samples::from_flat(2, vec![0.0; 6]).unwrap();
        assert!(matches!(
            Trajectory::new(vec![0.0, 1.0], s.clone()),
            Err(TrajectoryError::LengthMismatch { .. })
        ));
        assert!(matches!(
            Trajectory::new(vec![0.0, 1.0, 1.0], s.clone()),
            Err(TrajectoryError::TimeNotIncreasing { index: 2, .. })
        ));
        assert!(matches!(
            Trajectory::new(vec![0.0, f64::NAN, 2.0], s),
            Err(TrajectoryError::NonFinite {
                what: "time",
                index: 1
            })
        ));
        let bad = Samples::from_flat(2, vec![0.0, 0.0, f64::INFINITY, 0.0]).unwrap();
        assert!(matches!(
            Trajectory::new(vec![0.0, 1.0], bad),
            Err(TrajectoryError::NonFinite {
                what: "states",
                index: 1
            })
        ));
        assert!(matches!(
            Samples::from_flat(3, vec![0.0; 4]),
            Err(TrajectoryError::DimensionMismatch { .. })
        ));
        assert_eq!(Samples::new(0), Err(TrajectoryError::ZeroDimension));
    }

    #[test]
    fn push_checks_order_dimension_and_velocities() {
        let mut t = Trajectory::empty(2, true).unwrap();
        t.push(0.0, &[1.0, 2.0], Some(&[0.0, 0.0])).unwrap();
        assert!(t.push(0.0, &[1.0, 2.0], Some(&[0.0, 0.0])).is_err());
        assert!(t.push(1.0, &[1.0], Some(&[0.0, 0.0])).is_err());
        assert!(t.push(1.0, &[1.0, 2.0], None).is_err());
        assert!(t.push(1.0, &[1.0, f64::NAN], Some(&[0.0, 0.0])).is_err());
        t.push(1.0, &[3.0, 4.0], Some(&[1.0, 1.0])).unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t.states().get(1), &[3.0, 4.0]);
        assert_eq!(t.velocities().unwrap().len(), 2);
    }

    #[test]
    fn resampling_a_path_linear_in_time_is_exact() {
        // x(t) = (2t + 1, -t) sampled at uneven times; any linear interpolation reproduces it.
        let t = line(11);
        let r = t.resample(37).unwrap();
        assert_eq!(r.len(), 37);
        assert_eq!(r.times()[0], 0.0);
        assert_eq!(r.times()[36], 100.0);
        for (time, x) in r.times().iter().zip(r.states().iter()) {
            assert!((x[0] - (2.0 * time + 1.0)).abs() < 1e-12);
            assert!((x[1] + time).abs() < 1e-12);
        }
        assert!(line(1).resample(10).is_err());
    }
}

/// A trajectory could not be built from the data handed in.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// Vectors of dimension zero are not states.
    #[error("dimension must be at least 1")]
    ZeroDimension,
    /// Flat data whose length is not a multiple of the dimension, or a vector of the wrong size.
    #[error("dimension mismatch: expected {expected}, found {found}")]
    DimensionMismatch {
        /// The required dimension (or length).
        expected: usize,
        /// What was handed in.
        found: usize,
    },
    /// Times, states and velocities do not have the same number of samples.
    #[error("length mismatch: {times} times but {samples} {what}")]
    LengthMismatch {
        /// Number of time stamps.
        times: usize,
        /// Number of samples of the other series.
        samples: usize,
        /// Which series.
        what: &'static str,
    },
    /// A value is NaN or infinite.
    #[error("non-finite {what} at sample {index}")]
    NonFinite {
        /// Which series.
        what: &'static str,
        /// The sample index.
        index: usize,
    },
    /// Time stamps must increase strictly.
    #[error("time does not increase at sample {index} ({previous} then {current})")]
    TimeNotIncreasing {
        /// The sample index of the offending time.
        index: usize,
        /// The time before it.
        previous: f64,
        /// The offending time.
        current: f64,
    },
    /// An operation needs more samples than the trajectory has.
    #[error("{what} needs at least {needed} samples, the trajectory has {found}")]
    TooShort {
        /// The operation.
        what: &'static str,
        /// Samples needed.
        needed: usize,
        /// Samples present.
        found: usize,
    },
}
