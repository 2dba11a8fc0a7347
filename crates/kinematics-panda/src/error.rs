//! Errors of the robot model.

use thiserror::Error;

/// What can go wrong building the robot or checking a configuration.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PandaError {
    /// The URDF text did not parse.
    #[error("the URDF does not parse: {0}")]
    Urdf(String),
    /// The URDF parsed but is not a Panda this crate can use.
    #[error("unsupported robot description: {0}")]
    Description(String),
    /// A configuration has the wrong number of joints.
    #[error("a configuration has {actual} joint values, the Panda has {expected}")]
    WrongLength {
        /// Joints of the robot.
        expected: usize,
        /// Values given.
        actual: usize,
    },
    /// A joint value is NaN or infinite.
    #[error("joint {joint} ({name}) is not finite: {value}")]
    NonFinite {
        /// Joint index (0-based).
        joint: usize,
        /// Joint name.
        name: String,
        /// The value.
        value: f64,
    },
    /// A joint value is outside the URDF limits.
    #[error("joint {joint} ({name}) = {value} rad is outside its limits [{lower}, {upper}]")]
    OutsideLimits {
        /// Joint index (0-based).
        joint: usize,
        /// Joint name.
        name: String,
        /// The value.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// A collision mesh is missing, does not parse or is not closed.
    #[error("collision mesh: {0}")]
    Mesh(String),
    /// Fitting a link's distance field failed.
    #[error("fitting the robot distance field: {0}")]
    Fit(String),
    /// No link of that name.
    #[error("no link named {0:?}")]
    UnknownLink(String),
    /// A finger opening outside its range.
    #[error("finger opening {value} m is outside [0, {upper}]")]
    FingerOpening {
        /// The value.
        value: f64,
        /// The prismatic joint's upper limit.
        upper: f64,
    },
    /// A point cloud without points.
    #[error("the point cloud is empty")]
    EmptyCloud,
    /// Inverse kinematics found no configuration within the limits for the target.
    #[error("unreachable: {0}")]
    Unreachable(String),
    /// A point cloud with a NaN or infinite coordinate.
    #[error("point {index} of the cloud is not finite")]
    NonFinitePoint {
        /// Index of the point.
        index: usize,
    },
}
