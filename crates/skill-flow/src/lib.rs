//! A skill contractive by construction: `f(x) = J_φ(x)⁻¹ g(φ(x))`, the pullback of a
//! contracting latent field `g` (`Dg ≤ −λ`: `g(y) = −(v₀/(‖y‖ + r_c) + λ) y`) through a learned diffeomorphism `φ` of ℝᴰ built from
//! affine coupling layers (bounded log-scales, smooth `tanh` conditioners, each layer's inverse
//! and Jacobian in closed form).
//!
//! The field contracts at rate `λ` in the metric `M(x) = J_φᵀ J_φ`, whatever the weights
//! (proof in `docs/decisions/0018-flow-skill.md`), and unlike the NCDS its Euclidean distance
//! to the goal may grow along the way, so demonstrations that swing out can be followed.
//! Training runs on `candle` (CPU) and produces plain [`FlowWeights`]; inference
//! ([`FlowSkill`]) is allocation-free with the exact Jacobian `Df`, in any dimension `D ≥ 2`.
//!
//! ```
//! use fields::{ContractiveSystem, Diffeomorphism, VectorField};
//! use nalgebra::Vector2;
//! use skill_flow::{Architecture, FlowSkill, FlowWeights, LatentField, Normalisation};
//!
//! // A random (untrained) map: the field still converges to the goal at the latent rate.
//! let norm = Normalisation { goal: vec![1.0, 2.0], scale: 10.0, time_scale: 4.0 };
//! let arch = Architecture { head_std: 0.3, ..Architecture::default() };
//! let latent = LatentField { rate: 3.0, speed: 1.0, core: 0.1 };
//! let weights = FlowWeights::initial(2, &arch, latent, norm, 7).unwrap();
//! let skill = FlowSkill::<2>::new(&weights).unwrap();
//! assert!(skill.velocity(&Vector2::new(1.0, 2.0)).unwrap().norm() < 1e-12);
//! assert_eq!(skill.claimed_rate(), Some(0.75));
//! let x = Vector2::new(-3.0, 5.0);
//! let back = skill.map().inverse(&skill.map().forward(&x).unwrap()).unwrap();
//! assert!((back - x).norm() < 1e-12);
//! ```

mod error;
mod model;
mod train;

pub use error::FlowSkillError;
pub use model::{
    CouplingLayer, CouplingMap, FlowSkill, FlowWeights, LatentField, MAX_HIDDEN, Normalisation,
};
pub use train::{
    Architecture, TRAINER_REVISION, TrainConfig, TrainReport, TrainingSet, reference_velocities,
    train,
};

#[cfg(test)]
mod tests;
