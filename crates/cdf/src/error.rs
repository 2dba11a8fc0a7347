//! What can go wrong building or asking the configuration-space distance field.

/// A CDF error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CdfError {
    /// A grid or projection parameter out of its domain.
    #[error("CDF configuration: {0}")]
    Config(String),
    /// A point or configuration with a non-finite coordinate.
    #[error("non-finite {0}")]
    NonFinite(&'static str),
    /// The data belong to another robot (other pieces or joints).
    #[error("the data do not fit this robot: {0}")]
    Mismatch(String),
}
