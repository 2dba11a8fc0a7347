//! The Franka Emika Panda for `sdt`: its kinematics read from the official URDF (vendored in
//! `data/panda/` and compiled in, so [`Panda::new`] needs no files), link poses for any
//! configuration, geometric Jacobians of any link frame or attached point, joint limits and
//! typed validation of configurations.
//!
//! Forward kinematics write into a fixed-size [`Poses`] (no allocation) by walking the URDF's
//! joint tree; nothing is hand-copied from DH tables. The robot distance field and the exact
//! mesh distances build on these poses.
//!
//! ```
//! use kinematics_panda::{Panda, PandaError};
//!
//! let panda = Panda::new();
//! // The "ready" pose; a wrong length or a value outside the limits is a typed error.
//! let q = panda.config(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]).unwrap();
//! assert!(matches!(panda.config(&[0.0; 6]), Err(PandaError::WrongLength { .. })));
//! let poses = panda.forward_kinematics(&q);
//! let tcp = poses.get(panda.link("panda_hand_tcp").unwrap());
//! // The TCP is in front of the base at a comfortable working height.
//! assert!(tcp.translation.x > 0.2 && tcp.translation.z > 0.2 && tcp.translation.z < 0.6);
//! ```

mod error;
mod geometry;
mod hulls;
mod ik;
mod nearest;
mod rdf;
mod robot;

pub use error::PandaError;
pub use geometry::{COLLISION_STL, LinkMesh, RobotMeshes};
pub use hulls::{
    Clearance, Held, HullFaces, Obstacles, PLATE, Piece, PosedRobot, RobotHulls, held_plate,
    parry_pose,
};
pub use ik::{IkConfig, IkSolution, orientation};
pub use nearest::{Exactness, NearestFirstCloud, NearestFirstDistance};
pub use rdf::{
    Attached, BOUND_FLOPS, CLOUD_BLOCK, CloudRuns, CloudWork, JOINT_GRADIENT_FLOPS, LinkFit,
    LinkSdf, QUERY_RANGE, ROTATE_FLOPS, RdfConfig, RdfJet, RdfQuery, RobotCloudDistance, RobotSdf,
    SPHERE_FLOPS, TRANSFORM_FLOPS, fit_link, link_box, link_samples, surface_samples,
};
pub use robot::{
    ARM_JOINTS, CollisionMesh, Jacobian, LinkId, MAX_LINKS, PANDA_URDF, Panda, Pose, Poses,
};

#[cfg(test)]
mod tests;
