//! Scenes for the robot study: solid primitives (boxes, cylinders, capsules, spheres) grouped
//! into named bodies, some articulated (a door on a hinge, racks on slides), read from a
//! documented, versioned description (`docs/scene-format.md`; `formats::scene` reads and
//! writes its JSON) and validated with errors that name the body and part at fault.
//!
//! [`Scene::posed`] places every body at a state of the joints and gives the scene's exact
//! signed distance, with gradient and Hessian, as a `fields::DistanceFieldHessian<3>` (and
//! each body's apart); [`kitchen`] is the default kitchen with its dishwasher, in the Panda's
//! base frame. [`PosedScene::cast_ray`] casts rays against it exactly (parry).
//!
//! ```
//! use fields::DistanceField;
//! use nalgebra::Vector3;
//! use scene::{Scene, SceneState, kitchen};
//!
//! let scene = Scene::from_spec(kitchen::kitchen()).unwrap();
//! // In front of the closed door, 10 cm out: 10 cm from the scene (the door's panel).
//! let (x, y) = (kitchen::FRONT_X - kitchen::DOOR[1] - 0.10, kitchen::DISHWASHER_Y + 0.25);
//! let p = Vector3::new(x, y, kitchen::FLOOR_Z + 0.5);
//! let closed = scene.posed(&SceneState::new()).unwrap();
//! assert!((closed.distance(&p) - 0.10).abs() < 1e-9);
//! // With the door open the same point is farther from everything.
//! let open = SceneState::from([("door".to_string(), kitchen::DOOR_MAX)]);
//! assert!(scene.posed(&open).unwrap().distance(&p) > 0.10);
//! // A door cannot open beyond its limit.
//! assert!(scene.posed(&SceneState::from([("door".to_string(), 2.0)])).is_err());
//! ```

mod camera;
mod cloud;
mod error;
mod format;
pub mod kitchen;
mod raster;
mod ray;
mod render;
mod scene;
mod skill;
mod tiles;

pub use camera::{
    CameraError, DepthCamera, DepthImage, DepthNoise, Intrinsics, NOTHING, PieceBounds, RayTarget,
};
pub use cloud::{CloudMap, MergeCounts, NearestPoints, VOXEL};
pub use error::SceneError;
pub use format::{BodySpec, FORMAT_VERSION, JointSpec, PartSpec, PoseSpec, SceneSpec, ShapeSpec};
pub use raster::{ConvexFaces, FixedImage};
pub use scene::{
    Body, Jet, Joint, JointRange, Part, PosedPart, PosedScene, Scene, SceneState, Solid,
};
pub use skill::{HeldSpec, PartRef, SKILL_FORMAT_VERSION, SkillScript, Variation, Waypoint};
pub use tiles::TILE;

#[cfg(test)]
mod tests;
