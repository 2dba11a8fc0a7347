//! Neural signed distance fields: the hourglass MLP of the paper (128-64-32-32) in 2-D or 3-D,
//! trained with `candle` on distance and gradient samples, evaluated on a hand-written path.
//!
//! Training ([`train`]) minimises `10·L_SDF + 0.1·L_grad + 0.01·L_eik + 0.01·L_tension`
//! (docs/method.md §2), with the input gradient and Hessian carried through the forward pass by
//! tangent propagation. Inference ([`MlpSdf`]) computes value, gradient and Hessian by the same
//! forward-mode rule on stack arrays, with no allocation and no training graph.
//!
//! ```
//! use fields::{Circle, DistanceField};
//! use nalgebra::Vector2;
//! use sdf_mlp::{MlpSdf, TrainConfig, train};
//!
//! // A tiny network learns the sign of a circle in a few epochs.
//! let circle = Circle::new(Vector2::zeros(), 0.5).unwrap();
//! let points: Vec<Vector2<f64>> = (0..1600)
//!     .map(|i| Vector2::new((i % 40) as f64 / 19.5 - 1.0, (i / 40) as f64 / 19.5 - 1.0))
//!     .collect();
//! let values: Vec<f64> = points.iter().map(|p| circle.distance(p)).collect();
//! let grads: Vec<_> = points.iter().map(|p| circle.distance_and_gradient(p).1).collect();
//! let config = TrainConfig { hidden: vec![16, 16], epochs: 60, batch_size: 400, learning_rate: 1e-2, ..TrainConfig::default() };
//! let (weights, _) = train(&points, &values, &grads, Vector2::zeros(), 1.0, &config, |_, _| {}).unwrap();
//! let field = MlpSdf::<2>::new(weights).unwrap();
//! assert!(field.distance(&Vector2::zeros()) < 0.0);
//! assert!(field.distance(&Vector2::new(0.9, 0.9)) > 0.0);
//! ```

mod along;
mod error;
mod model;
mod train;

pub use along::{AlongJet, MAX_ALONG, MlpAlong};
/// The precision of a training graph ([`TrainConfig::dtype`]), re-exported so that users need
/// not depend on `candle` to choose it.
pub use candle_core::DType;
pub use error::MlpError;
pub use model::{Activation, Dense, INPUT_LIMIT, MAX_WIDTH, MlpSdf, MlpWeights};
pub use train::{
    PointJet, TrainConfig, TrainReport, reference_jets, reference_jets_along, train, train_along,
};

#[cfg(test)]
mod tests;
