//! Typed errors of model construction and training.

/// Why a flow skill could not be built or trained.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FlowSkillError {
    /// Weights are inconsistent with each other or with the requested dimension.
    #[error("invalid flow skill: {0}")]
    InvalidModel(String),
    /// Training data are unusable.
    #[error("invalid training data: {0}")]
    InvalidData(String),
    /// A training setting is out of range.
    #[error("invalid training config: {0}")]
    InvalidConfig(String),
    /// The loss became NaN or infinite.
    #[error("the training loss became non-finite at step {step}")]
    NonFiniteLoss {
        /// 0-based optimiser step.
        step: usize,
    },
    /// The training library reported an error.
    #[error("candle: {0}")]
    Backend(String),
}

impl From<candle_core::Error> for FlowSkillError {
    fn from(e: candle_core::Error) -> Self {
        Self::Backend(e.to_string())
    }
}
