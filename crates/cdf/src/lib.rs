//! The Panda's configuration-space distance field (CDF, Li et al., RSS 2024): for a workspace
//! point `p` and a configuration `q`, the joint-space distance (rad) from `q` to the nearest
//! configuration at which the robot touches `p`, negative when `p` is inside the robot.
//!
//! A piece of the robot (a link's hull, a held object) moved by the first `k` arm joints
//! touches `p` on a set of `k`-joint prefixes; the rest of the configuration is free, so the
//! distance is that of `q`'s prefix to the set. Rotating joint 1 turns the whole arm about the
//! base's z axis, so the touching set of a point at angle `φ` about that axis is the set of the
//! point at angle 0 shifted by `φ` in joint 1: the data ([`CdfData`]) are touching prefixes,
//! found by projecting seeded starts onto the zero set of the exact distance
//! ([`project_to_touching`]), at the nodes of a grid in `(r, z)` only. The field ([`Cdf`]) is
//! exact by construction: the distance to the nearest stored prefix, blended over the four
//! nodes around the point, so that `q − Γ ∇Γ` lands on a stored touching configuration.
//!
//! ```
//! use cdf::{Cdf, CdfConfig, CdfData};
//! use kinematics_panda::{Panda, RobotHulls, RobotMeshes};
//! use nalgebra::Point3;
//!
//! let panda = Panda::new();
//! let hulls = RobotHulls::new(&RobotMeshes::new(&panda)?)?;
//! // A tiny grid around one point in front of the robot, a few starts per node.
//! let config = CdfConfig { r: [0.45, 0.55], z: [0.35, 0.45], spacing: 0.1, starts: 4, ..CdfConfig::default() };
//! let data = CdfData::generate(&panda, &hulls, &config, |_, _| {})?;
//! let cdf = Cdf::new(data)?;
//! let q = panda.config(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])?;
//! let gamma = cdf.unsigned(&Point3::new(0.5, 0.0, 0.4), &q)?;
//! assert!(gamma.distance > 0.0 && gamma.distance.is_finite());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod data;
mod error;
mod field;
mod held;
mod net;
mod touch;

pub use data::{CdfConfig, CdfData, ContactSet, Grid};
pub use error::CdfError;
pub use field::{Cdf, CdfCloud, CdfJet, CdfNearestFirst, Estimate, NO_TOUCH, PointConfigField};
pub use held::{HeldByLever, HeldCloud, lever_bound};
pub use net::{
    CdfNet, DistillConfig, DistillSamples, FEATURE_PER_METRE, FEATURES, distill,
    distillation_samples, train_distilled,
};
pub use touch::{Contact, contacts, piece_distance, project_to_touching, reference_distance};

#[cfg(test)]
mod held_tests;
#[cfg(test)]
mod net_tests;
#[cfg(test)]
mod tests;
