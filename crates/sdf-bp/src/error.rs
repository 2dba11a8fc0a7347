//! Errors of construction and fitting.

/// Why a Bernstein field could not be built or fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BpError {
    /// The basis size is outside `2..=MAX_BASIS`.
    #[error("{n} basis functions per axis is outside the supported range 2..={max}")]
    BasisSize {
        /// The requested size.
        n: usize,
        /// [`crate::MAX_BASIS`].
        max: usize,
    },
    /// The box is empty, inverted or not finite.
    #[error("the box must have finite corners with lower < upper on every axis (axis {axis})")]
    InvalidBox {
        /// The first offending axis.
        axis: usize,
    },
    /// The weight vector does not have `n^D` finite entries.
    #[error("expected {expected} finite weights, found {found} (or a non-finite one)")]
    Weights {
        /// `n^D`.
        expected: usize,
        /// What was given.
        found: usize,
    },
    /// Sample arrays of different lengths, or too few samples for the unknowns.
    #[error("invalid samples: {0}")]
    Samples(String),
    /// A sample lies outside the fitting box or is not finite.
    #[error("sample {index} is outside the box or not finite")]
    SampleOutsideBox {
        /// Its position in the input.
        index: usize,
    },
    /// A fitting setting is out of range.
    #[error("invalid fit config: {0}")]
    Config(String),
    /// The solve produced non-finite weights (rank deficient without ridge).
    #[error("the least-squares solve failed: {0}")]
    Solve(String),
}
