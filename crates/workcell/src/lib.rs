//! The Panda in its scene, for the robot study: the exact signed distance between the robot
//! and the scene (`Γ_true`, from the convex hulls of the collision meshes, so penetration depth
//! is exact too), a depth camera on the hand that sees the scene and the robot's own links,
//! and the paper's cloud pipeline that removes the robot's points with its learned field.
//!
//! The scene (`scene`) and the robot (`kinematics-panda`) know nothing of each other; this
//! crate puts them together through parry's shapes. Everything here is computation: the
//! command line times the steps and writes the files.
//!
//! ```
//! use kinematics_panda::{Panda, RobotHulls, RobotMeshes};
//! use scene::{Scene, SceneState, kitchen};
//! use workcell::SceneTruth;
//!
//! let panda = Panda::new();
//! let hulls = RobotHulls::new(&RobotMeshes::new(&panda).unwrap()).unwrap();
//! let scene = Scene::from_spec(kitchen::kitchen()).unwrap();
//! let posed = scene.posed(&SceneState::new()).unwrap();
//! // The base never moves: its clearance is the layout's, not the motion's.
//! let base = panda.link("panda_link0").unwrap();
//! let truth = SceneTruth::new(&scene, &posed, &[base]).unwrap();
//! // At the ready pose the arm is clear of the kitchen.
//! let q = panda.config(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]).unwrap();
//! let clearance = truth.clearance(&hulls.posed(&panda.forward_kinematics(&q))).unwrap();
//! assert!(clearance.distance > 0.05);
//! ```

mod demos;
mod error;
mod perception;
mod sweep;
mod tracker;
mod truth;
mod wrist;

pub use demos::{
    Demo, DemoAudit, audit, demo_ik, demonstrate, goal_spread, held_object, script_scene,
};
pub use error::WorkcellError;
pub use perception::{
    BOX_SLACK, FrameCounts, RobotFilter, audit_frame, filter_and_merge, merge_frame,
};
pub use sweep::{Sweep, View};
pub use tracker::{IMPEDANCE_OMEGA, JointState, Tracker};
pub use truth::SceneTruth;
pub use wrist::{RobotTarget, SEEN_ROBOT, SEEN_SCENE, SelfView, WristCamera, default_mount};

#[cfg(test)]
mod demos_tests;
#[cfg(test)]
mod tests;
