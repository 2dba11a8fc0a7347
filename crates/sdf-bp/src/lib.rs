//! Bernstein-polynomial signed distance fields: a smooth, analytic stand-in for any obstacle or
//! robot link, in 2-D or 3-D, with exact gradients and Hessians.
//!
//! A [`BernsteinSdf`] is a tensor product of `n` Bernstein polynomials per axis on a box mapped
//! to the unit cube, extended outside the box by the Euclidean distance to the box. Because the
//! field is linear in its weights, [`fit`] finds them by one ridge-regularised, surface-weighted
//! least-squares solve (QR, `faer`) from distance samples and optional gradient samples.
//!
//! ```
//! use fields::{Circle, DistanceField};
//! use nalgebra::Vector2;
//! use sdf_bp::{FitConfig, fit};
//!
//! // Fit n = 8 to a circle of radius 0.5 sampled on a 60 × 60 grid over [−1, 1]².
//! let circle = Circle::new(Vector2::zeros(), 0.5).unwrap();
//! let points: Vec<Vector2<f64>> = (0..3600)
//!     .map(|i| Vector2::new((i % 60) as f64 / 59.0 * 2.0 - 1.0, (i / 60) as f64 / 59.0 * 2.0 - 1.0))
//!     .collect();
//! let distances: Vec<f64> = points.iter().map(|p| circle.distance(p)).collect();
//! let config = FitConfig::new(8, Vector2::new(-1.0, -1.0), Vector2::new(1.0, 1.0));
//! let (field, _stats) = fit(&config, &points, &distances, None).unwrap();
//! let d = field.distance(&Vector2::new(0.5, 0.0));
//! assert!(d.abs() < 0.01, "surface point: {d}");
//! assert!(field.distance(&Vector2::zeros()) < 0.0 && field.distance(&Vector2::new(3.0, 0.0)) > 2.0);
//! ```

mod basis;
mod error;
mod field;
mod fit;
pub mod subdivide;

pub use basis::MAX_BASIS;
pub use error::BpError;
pub use field::BernsteinSdf;
pub use fit::{FitConfig, FitStats, fit};

#[cfg(test)]
mod tests;
