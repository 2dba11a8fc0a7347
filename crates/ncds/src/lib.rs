//! Neural contractive dynamical systems (NCDS): skills learned from demonstrations as vector
//! fields whose model Jacobian `Ĵ(q) = −(G_θ(q)ᵀ G_θ(q) + diag(ε))` is negative definite by
//! construction, with the velocity recovered by a line integral of `Ĵ` from the goal
//! (docs/method.md §1, paper eqs. 9-14).
//!
//! Training runs on `candle` (CPU) and produces plain [`NcdsWeights`]; inference is a
//! hand-written, allocation-free evaluation of the same network ([`Ncds`]), with an exact
//! analytic Jacobian of the *implemented* field so that its contraction can be audited rather
//! than assumed. Any state dimension `D` works (2 for LASA, 7 for robot joints).
//!
//! ```
//! use fields::{ContractiveSystem, VectorField};
//! use ncds::{Ncds, NcdsWeights, Normalisation};
//! use nalgebra::Vector2;
//!
//! // An untrained network with the default shape: still contractive in its model Jacobian.
//! let norm = Normalisation { goal: vec![0.0, 0.0], scale: 40.0, time_scale: 0.005 };
//! let weights = NcdsWeights::initial(2, &[16, 16], 8, 1e-3, norm, 7).unwrap();
//! let model = Ncds::<2>::new(&weights).unwrap();
//! assert_eq!(model.velocity(&Vector2::zeros()).unwrap(), Vector2::zeros());
//! assert!(model.claimed_rate().unwrap() > 0.0);
//! ```

mod error;
mod fast;
mod fused;
mod model;
mod quadrature;
mod train;

pub use error::NcdsError;
pub use fast::TANH_FLOPS;
pub use model::{LANES, Layer, MAX_NODES, MAX_WIDTH, Ncds, NcdsWeights, Normalisation};
pub use quadrature::gauss_legendre_unit;
pub use train::{
    TRAINER_REVISION, TrainConfig, TrainReport, TrainingSet, reference_forward, train,
};
