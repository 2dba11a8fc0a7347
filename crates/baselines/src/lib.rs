//! The methods the SDF diffeomorphic transform is compared with (docs/method.md §4), each driven by
//! the same distance fields (`fields::ConfigDistanceField`) and base skills as SDC/SDDC in any
//! dimension, each a method of `diffeo_flow`'s execution step (`diffeo_flow::Avoidance`), so
//! runners and metrics treat every method alike.
//!
//! [`ModulationMatrix`] (Huber et al., (34)) scales the skill's velocity along and across the
//! obstacle's normal, [`MultiModulation`] combines several obstacles by distance weights;
//! [`Arpf`] (37)-(38) subtracts the gradient of a repulsive potential. The three are
//! `fields::Modulation`s of the skill's velocity (`fields::Modulated` makes one a vector field,
//! `diffeo_flow::ModulatedSkill` a method of the execution step);
//! [`NaturalGradientDt`] (36) is the diffeomorphic transform with the natural-gradient pullback
//! `ẏ = (J_ψᵀJ_ψ)⁻¹ f_c(ψ(y))` over `diffeo-flow`'s ψ. [`HilbertMap`] is the occupancy model
//! of the original DT (logistic regression on RBF features); as a field it gives the
//! free-space margin `1 − 2p`, so the same flow and DT run on it.
//!
//! ```
//! use baselines::{Arpf, ModulationMatrix};
//! use fields::{Circle, LinearSystem, Modulated, PointRobot, VectorField};
//! use nalgebra::{Matrix2, Vector2};
//!
//! let scene = PointRobot(Circle::new(Vector2::zeros(), 0.5).unwrap());
//! let skill = LinearSystem::new(-Matrix2::identity(), Vector2::new(2.0, 0.0)).unwrap();
//! let mm = Modulated { base: skill.clone(), modulation: ModulationMatrix::new(scene) };
//! // Heading straight at the circle from the left: the normal component is damped.
//! let y = Vector2::new(-0.7, 0.0);
//! assert!(mm.velocity(&y).unwrap().x < skill.velocity(&y).unwrap().x);
//! let arpf = Modulated { base: skill, modulation: Arpf::new(scene) };
//! assert!(arpf.velocity(&y).unwrap().x.is_finite());
//! ```

mod arpf;
mod dt;
mod hilbert;
mod mm;

pub use arpf::Arpf;
pub use dt::NaturalGradientDt;
pub use hilbert::{FitSummary, HilbertConfig, HilbertError, HilbertMap};
pub use mm::{MAX_OBSTACLES, ModulationMatrix, MultiModulation};

#[cfg(test)]
mod tests;
