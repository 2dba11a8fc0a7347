//! Exact 3-D primitive distance fields.

use nalgebra::{Matrix3, Vector3};

use crate::error::GeometryError;
use crate::field::{DistanceField, DistanceFieldHessian};

mod solids;
pub use solids::{Capsule, Cuboid, Sphere, length_and_unit};

/// A solid cylinder along the `z` axis of its frame, centred at the origin, with `radius` and
/// half height `half_height` (a plate is a flat one: radius ≫ half height).
///
/// Where the gradient is not defined (on the axis deep inside a tall cylinder, where every
/// radial direction is nearest) the `x` direction is returned with a zero Hessian.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder {
    radius: f64,
    half_height: f64,
}

impl Cylinder {
    /// A cylinder; both dimensions must be positive and finite.
    pub fn new(radius: f64, half_height: f64) -> Result<Self, GeometryError> {
        for (name, v) in [("radius", radius), ("half_height", half_height)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(GeometryError::InvalidParameter {
                    shape: "cylinder",
                    name,
                    value: v,
                    requirement: "positive",
                });
            }
        }
        Ok(Self {
            radius,
            half_height,
        })
    }

    /// Radius.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Half height.
    pub fn half_height(&self) -> f64 {
        self.half_height
    }
}

impl DistanceFieldHessian<3> for Cylinder {
    fn distance_gradient_hessian(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>, Matrix3<f64>) {
        let rho = crate::length(p.x, p.y);
        let (dr, dz) = (rho - self.radius, p.z.abs() - self.half_height);
        let sz = if p.z >= 0.0 { 1.0 } else { -1.0 };
        // ∇ρ and ∇²ρ (undefined on the axis: x direction, zero curvature).
        // (On the axis, or so near that 1/ρ overflows.)
        let (n, curv) = if rho > 0.0 && (1.0 / rho).is_finite() {
            let n2 = crate::unit(p.x, p.y, rho);
            let mut h = Matrix3::zeros();
            h.fixed_view_mut::<2, 2>(0, 0)
                .copy_from(&((nalgebra::Matrix2::identity() - n2 * n2.transpose()) / rho));
            (Vector3::new(n2.x, n2.y, 0.0), h)
        } else {
            (Vector3::x(), Matrix3::zeros())
        };
        let ez = Vector3::new(0.0, 0.0, sz);
        if dr > 0.0 && dz > 0.0 {
            // Nearest point on the rim circle: Γ = ‖(dr, dz)‖ of (ρ, |z|).
            let l = crate::length(dr, dz);
            // Unit even where the length saturated (dividing by it would not be).
            let u = crate::unit(dr, dz, l);
            let (ga, gb) = (u.x, u.y);
            let l3 = l * l * l;
            let (gaa, gbb, gab) =
                if l3.is_finite() && (dz * dz).is_finite() && (dr * dr).is_finite() {
                    (dz * dz / l3, dr * dr / l3, -dr * dz / l3)
                } else {
                    // Far out the cubes overflow: the same terms from the unit direction.
                    (gb * gb / l, ga * ga / l, -ga * gb / l)
                };
            let h = gaa * n * n.transpose()
                + gab * (n * ez.transpose() + ez * n.transpose())
                + gbb * ez * ez.transpose()
                + ga * curv;
            (l.min(f64::MAX), ga * n + gb * ez, h)
        } else if dr > dz {
            // The side is nearest (outside beside it, or inside nearer to it than to a cap).
            (dr.min(f64::MAX), n, curv)
        } else {
            (dz.min(f64::MAX), ez, Matrix3::zeros())
        }
    }
}

impl DistanceField<3> for Cylinder {
    fn distance_and_gradient(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let (d, g, _) = self.distance_gradient_hessian(p);
        (d, g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fd;
    use proptest::prelude::*;

    #[test]
    fn values_at_known_points() {
        let c = Cylinder::new(0.1, 0.005).unwrap();
        let cases = [
            (Vector3::new(0.0, 0.0, 0.0), -0.005),
            (Vector3::new(0.0, 0.0, 0.02), 0.015),
            (Vector3::new(0.0, 0.2, 0.0), 0.1),
            (
                Vector3::new(0.13, 0.0, 0.009),
                (0.03f64 * 0.03 + 0.004 * 0.004).sqrt(),
            ),
            (Vector3::new(0.0, 0.098, -0.001), -0.002),
        ];
        for (p, d) in cases {
            assert!(
                (c.distance(&p) - d).abs() < 1e-12,
                "{p}: {} vs {d}",
                c.distance(&p)
            );
        }
        assert!(Cylinder::new(0.0, 1.0).is_err() && Cylinder::new(1.0, f64::NAN).is_err());
    }

    proptest! {
        #[test]
        fn gradient_and_hessian_match_finite_differences(
            x in -0.3..0.3f64, y in -0.3..0.3f64, z in -0.1..0.1f64
        ) {
            let c = Cylinder::new(0.12, 0.03).unwrap();
            let p = Vector3::new(x, y, z);
            // Stay off the region boundaries, where the field is only C¹ (or C⁰ inside).
            let (dr, dz) = (p.xy().norm() - 0.12, z.abs() - 0.03);
            prop_assume!(dr.abs() > 1e-3 && dz.abs() > 1e-3 && (dr - dz).abs() > 1e-3);
            prop_assume!(p.xy().norm() > 1e-2 && z.abs() > 1e-3);
            let (_, g, h) = c.distance_gradient_hessian(&p);
            let g_fd = fd::gradient(|q| c.distance(q), &p, 1e-6);
            prop_assert!((g - g_fd).norm() < 1e-6, "{g} vs {g_fd}");
            let h_fd = fd::jacobian(|q| c.distance_and_gradient(q).1, &p, 1e-6);
            prop_assert!((h - h_fd).norm() < 1e-4 * (1.0 + h.norm()), "{h} vs {h_fd}");
            if dr > 0.0 || dz > 0.0 {
                prop_assert!((g.norm() - 1.0).abs() < 1e-12);
            }
        }
    }
}
