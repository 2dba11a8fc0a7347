//! Metrics that score an obstacle-avoiding rollout against the rollout of the same skill without
//! the obstacle: DTWD (58) as printed in the paper and classic DTW, `D_min` (59), RFC (30)-(31),
//! MJ (60), VM (32) and path length.
//!
//! Every metric is a function of trajectories ([`fields::Trajectory`]) or sequences of vectors
//! ([`fields::Samples`]) of any dimension, and every degenerate input (different dimensions, too
//! few samples, zero speed, non-finite values) is a typed [`MetricError`], never a panic or NaN.
//! The time derivatives behind RFC and MJ are second-order finite differences on the (possibly
//! uneven) time stamps, exposed as [`derivatives`]. The [`contraction`] module audits whether a
//! field that claims to contract actually does, and [`sdf`] scores a learned distance field
//! against an exact one.
//!
//! ```
//! use fields::{Samples, Trajectory};
//! // A quarter circle of radius 2 traversed at unit angular speed has curvature 1/2.
//! let times: Vec<f64> = (0..200).map(|i| i as f64 * 0.01).collect();
//! let flat = times.iter().flat_map(|t| [2.0 * t.cos(), 2.0 * t.sin()]).collect();
//! let arc = Trajectory::new(times, Samples::from_flat(2, flat).unwrap()).unwrap();
//! let k = metrics::max_curvature(&arc, &metrics::CurvatureConfig::default()).unwrap();
//! assert!((k - 0.5).abs() < 1e-3);
//! // Identical paths are at distance zero.
//! assert_eq!(metrics::dtwd(arc.states(), arc.states()).unwrap(), 0.0);
//! ```

pub mod contraction;
mod derivatives;
mod distance;
pub mod sdf;

pub use derivatives::{
    CurvatureConfig, curvature, derivatives, max_acceleration, max_curvature, mj, rfc,
};
pub use distance::{PathDistances, d_min, d_min_field, dtw, dtw_and_dtwd, dtwd, path_length, vm};

/// Why a metric could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MetricError {
    /// The two inputs have different dimensions.
    #[error("dimension mismatch: {first} vs {second}")]
    DimensionMismatch {
        /// Dimension of the first input.
        first: usize,
        /// Dimension of the second input.
        second: usize,
    },
    /// Two inputs that must be sampled together have different lengths.
    #[error("length mismatch: {first} vs {second} samples")]
    LengthMismatch {
        /// Length of the first input.
        first: usize,
        /// Length of the second input.
        second: usize,
    },
    /// The metric needs more samples.
    #[error("{what} needs at least {needed} samples, got {found}")]
    TooShort {
        /// The metric.
        what: &'static str,
        /// Samples needed.
        needed: usize,
        /// Samples given.
        found: usize,
    },
    /// An input value is NaN or infinite.
    #[error("non-finite value in {what} at sample {index}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// The sample index.
        index: usize,
    },
    /// A metric setting is out of range.
    #[error("invalid metric setting: {0}")]
    InvalidConfig(&'static str),
    /// No sample is usable (for example every velocity is zero, so no angle or curvature is
    /// defined).
    #[error("{what}: no sample has a defined value ({reason})")]
    NoDefinedSamples {
        /// The metric.
        what: &'static str,
        /// Why the samples were excluded.
        reason: &'static str,
    },
}

fn check_finite(s: &fields::Samples, what: &'static str) -> Result<(), MetricError> {
    match s.first_non_finite() {
        Some(index) => Err(MetricError::NonFinite { what, index }),
        None => Ok(()),
    }
}

fn check_same_dim(a: &fields::Samples, b: &fields::Samples) -> Result<(), MetricError> {
    if a.dim() == b.dim() {
        Ok(())
    } else {
        Err(MetricError::DimensionMismatch {
            first: a.dim(),
            second: b.dim(),
        })
    }
}
