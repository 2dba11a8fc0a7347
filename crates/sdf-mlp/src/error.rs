//! Errors of model construction and training.

/// Why a network could not be built or trained.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MlpError {
    /// Weights or settings are inconsistent (named by the message).
    #[error("invalid MLP SDF: {0}")]
    InvalidModel(String),
    /// Training data are unusable.
    #[error("invalid training data: {0}")]
    InvalidData(String),
    /// A training setting is out of range.
    #[error("invalid training config: {0}")]
    InvalidConfig(String),
    /// The loss became NaN or infinite.
    #[error("the training loss became non-finite at epoch {epoch} (step {step})")]
    NonFiniteLoss {
        /// 0-based epoch.
        epoch: usize,
        /// 0-based step within the epoch.
        step: usize,
    },
    /// The training library reported an error.
    #[error("candle: {0}")]
    Backend(String),
}

impl From<candle_core::Error> for MlpError {
    fn from(e: candle_core::Error) -> Self {
        Self::Backend(e.to_string())
    }
}
