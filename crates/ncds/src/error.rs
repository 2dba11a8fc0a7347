//! Errors of model construction and training.

/// Why a model could not be built or trained.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum NcdsError {
    /// Weights or configuration are inconsistent (named by the message).
    #[error("invalid NCDS model: {0}")]
    InvalidModel(String),
    /// Training data are unusable.
    #[error("invalid training data: {0}")]
    InvalidData(String),
    /// A training setting is out of range.
    #[error("invalid training config: {0}")]
    InvalidConfig(String),
    /// The loss became NaN or infinite.
    #[error("the training loss became non-finite at epoch {epoch} (batch {batch})")]
    NonFiniteLoss {
        /// 0-based epoch.
        epoch: usize,
        /// 0-based batch within the epoch.
        batch: usize,
    },
    /// The training library reported an error.
    #[error("candle: {0}")]
    Backend(String),
}

impl From<candle_core::Error> for NcdsError {
    fn from(e: candle_core::Error) -> Self {
        Self::Backend(e.to_string())
    }
}
