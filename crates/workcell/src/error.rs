//! What can go wrong putting the robot in its scene.

use kinematics_panda::PandaError;
use scene::{CameraError, SceneError};

/// Errors of the workcell.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WorkcellError {
    /// From the robot model.
    #[error(transparent)]
    Panda(#[from] PandaError),
    /// From the scene.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// From the camera.
    #[error(transparent)]
    Camera(#[from] CameraError),
    /// A `body/part` the scene does not have.
    #[error("the scene has no part {0}")]
    UnknownPart(String),
    /// A scene and a posed scene that do not belong together.
    #[error("{0}")]
    Mismatch(String),
    /// A skill script that cannot be followed: where in it, and why.
    #[error("skill script, {at}: {problem}")]
    Script {
        /// The field, or the demonstration and moment.
        at: String,
        /// What is wrong.
        problem: String,
    },
    /// A tracker whose parameters cannot be simulated.
    #[error("tracker: {0}")]
    Tracker(String),
    /// A filter margin that is negative or not finite.
    #[error("the filter margin {0} m is not a finite non-negative number")]
    Margin(f64),
}
