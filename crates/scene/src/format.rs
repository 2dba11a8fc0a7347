//! The scene description, as `formats::scene` reads and writes it in JSON
//! (`docs/scene-format.md`): bodies of solid
//! primitives, each body fixed to its parent or moving on a hinge or a slide.

/// The format version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// A whole scene file.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct SceneSpec {
    /// [`FORMAT_VERSION`].
    pub version: u32,
    /// Every body; a body's parent comes before or after it, in any order.
    pub bodies: Vec<BodySpec>,
}

/// A rigid body: named parts that move together.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct BodySpec {
    /// Unique among the bodies.
    pub name: String,
    /// The body it is mounted on (`None`: the world, the robot's base frame, z up).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub parent: Option<String>,
    /// The joint frame in the parent's frame (for a hinge: a point of its axis; for a slide: the
    /// body's frame at distance 0).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "PoseSpec::is_identity")
    )]
    pub pose: PoseSpec,
    /// How it moves relative to its parent.
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "JointSpec::is_fixed")
    )]
    pub joint: JointSpec,
    /// Its solids, in its own frame.
    pub parts: Vec<PartSpec>,
}

/// One solid primitive of a body.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct PartSpec {
    /// Unique within its body.
    pub name: String,
    /// The primitive and its size.
    pub shape: ShapeSpec,
    /// Its frame in the body's frame.
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "PoseSpec::is_identity")
    )]
    pub pose: PoseSpec,
}

/// The primitives, sized in metres, centred at their frame's origin.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(rename_all = "lowercase", deny_unknown_fields)
)]
pub enum ShapeSpec {
    /// A box with half extents along the frame's axes.
    Box {
        /// Half extents (x, y, z).
        half_extents: [f64; 3],
    },
    /// A cylinder along the frame's z axis.
    Cylinder {
        /// Radius.
        radius: f64,
        /// Half its height.
        half_height: f64,
    },
    /// The points within `radius` of a segment on the frame's z axis.
    Capsule {
        /// Radius.
        radius: f64,
        /// Half the segment's length.
        half_length: f64,
    },
    /// A ball.
    Sphere {
        /// Radius.
        radius: f64,
    },
}

/// A rigid transform: a translation (m) after a rotation by roll, pitch, yaw (rad, about the
/// fixed x, y, z axes in that order, as URDF writes them).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct PoseSpec {
    /// Translation.
    #[cfg_attr(feature = "serde", serde(default))]
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw.
    #[cfg_attr(feature = "serde", serde(default))]
    pub rpy: [f64; 3],
}

impl PoseSpec {
    /// The pose as an isometry: the translation after the roll-pitch-yaw rotation
    /// (`nalgebra`'s `from_euler_angles`, the convention the scene's parts use).
    pub fn isometry(&self) -> nalgebra::Isometry3<f64> {
        let [r, p, y] = self.rpy;
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(self.xyz[0], self.xyz[1], self.xyz[2]),
            nalgebra::UnitQuaternion::from_euler_angles(r, p, y),
        )
    }

    /// A translation.
    pub fn at(x: f64, y: f64, z: f64) -> Self {
        Self {
            xyz: [x, y, z],
            rpy: [0.0; 3],
        }
    }

    /// Whether this is the identity (then it is left out of the file).
    pub fn is_identity(&self) -> bool {
        self.xyz == [0.0; 3] && self.rpy == [0.0; 3]
    }
}

/// How a body moves relative to its parent. The joint value is an angle (rad) for a hinge and
/// a distance (m) for a slide, within `[min, max]`, and `default` when a state does not set it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(rename_all = "lowercase", deny_unknown_fields)
)]
pub enum JointSpec {
    /// Does not move.
    #[default]
    Fixed,
    /// Turns about `axis` through the joint frame's origin.
    Hinge {
        /// The axis in the joint frame (normalised when read).
        axis: [f64; 3],
        /// Lower limit.
        min: f64,
        /// Upper limit.
        max: f64,
        /// The value when none is given.
        #[cfg_attr(feature = "serde", serde(default))]
        default: f64,
    },
    /// Moves along `axis`.
    Slide {
        /// The direction in the joint frame (normalised when read).
        axis: [f64; 3],
        /// Lower limit.
        min: f64,
        /// Upper limit.
        max: f64,
        /// The value when none is given.
        #[cfg_attr(feature = "serde", serde(default))]
        default: f64,
    },
}

impl JointSpec {
    /// Whether the joint is fixed (then it is left out of the file).
    pub fn is_fixed(&self) -> bool {
        matches!(self, Self::Fixed)
    }
}
