//! The linear contractive system `ẋ = A (x − x*)`: the simplest base field, with an exact
//! Jacobian and an exact contraction rate.

use crate::error::{FieldError, GeometryError};
use crate::field::{ContractiveSystem, VectorField};
use crate::{Matrix, Vector};

/// `ẋ = A (x − x*)` with `A + Aᵀ` negative definite.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSystem<const D: usize> {
    a: Matrix<D>,
    attractor: Vector<D>,
    rate: f64,
}

impl<const D: usize> LinearSystem<D> {
    /// Builds the system; rejects `A` whose symmetric part is not negative definite (it would
    /// not be contractive in the identity metric) and non-finite entries.
    pub fn new(a: Matrix<D>, attractor: Vector<D>) -> Result<Self, GeometryError> {
        let finite = a.iter().chain(attractor.iter()).all(|v| v.is_finite());
        let sym = (a + a.transpose()) * 0.5;
        let largest = if finite {
            nalgebra::DMatrix::from_column_slice(D, D, sym.as_slice())
                .symmetric_eigenvalues()
                .max()
        } else {
            f64::NAN
        };
        if !finite || largest.is_nan() || largest >= 0.0 {
            return Err(GeometryError::InvalidParameter {
                shape: "linear system",
                name: "A",
                value: largest,
                requirement: "finite, with the largest eigenvalue of (A + Aᵀ)/2 negative",
            });
        }
        Ok(Self {
            a,
            attractor,
            rate: -largest,
        })
    }

    /// The system matrix `A`.
    pub fn matrix(&self) -> &Matrix<D> {
        &self.a
    }
}

impl<const D: usize> VectorField<D> for LinearSystem<D> {
    fn velocity(&self, x: &Vector<D>) -> Result<Vector<D>, FieldError> {
        if !x.iter().all(|v| v.is_finite()) {
            return Err(FieldError::NonFiniteInput);
        }
        Ok(self.a * (x - self.attractor))
    }

    fn jacobian(&self, _x: &Vector<D>) -> Result<Matrix<D>, FieldError> {
        Ok(self.a)
    }
}

impl<const D: usize> ContractiveSystem<D> for LinearSystem<D> {
    fn attractor(&self) -> Vector<D> {
        self.attractor
    }

    fn claimed_rate(&self) -> Option<f64> {
        Some(self.rate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    #[test]
    fn rejects_non_contractive_matrices() {
        assert!(LinearSystem::new(Matrix2::identity(), Vector2::zeros()).is_err());
        // Stable (eigenvalues -1, -1) but not contractive in the identity metric.
        let shear = Matrix2::new(-1.0, 10.0, 0.0, -1.0);
        assert!(LinearSystem::new(shear, Vector2::zeros()).is_err());
        let nan = Matrix2::new(f64::NAN, 0.0, 0.0, -1.0);
        assert!(LinearSystem::new(nan, Vector2::zeros()).is_err());
    }

    #[test]
    fn rate_is_the_symmetric_part_eigenvalue_and_jacobian_matches_fd() {
        let a = Matrix2::new(-2.0, 1.0, -1.0, -3.0);
        let s = LinearSystem::new(a, Vector2::new(1.0, 2.0)).unwrap();
        assert!((s.claimed_rate().unwrap() - 2.0).abs() < 1e-12);
        let x = Vector2::new(0.3, -0.7);
        let fd = crate::fd::jacobian_result(|y| s.velocity(y), &x, 1e-5).unwrap();
        assert!((fd - s.jacobian(&x).unwrap()).norm() < 1e-8);
        assert_eq!(s.velocity(&s.attractor()).unwrap(), Vector2::zeros());
        assert_eq!(
            s.velocity(&Vector2::new(f64::INFINITY, 0.0)),
            Err(FieldError::NonFiniteInput)
        );
    }
}
