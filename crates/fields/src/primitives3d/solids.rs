//! The sphere, the box and the capsule: exact signed distances with their gradients and
//! Hessians, finite for every finite point.

use nalgebra::{Matrix3, Vector3};

use crate::error::GeometryError;
use crate::field::{DistanceField, DistanceFieldHessian};

/// `‖v‖` and `v / ‖v‖`: the plain formulas where the squares neither overflow nor underflow,
/// else from `v` scaled by its largest component, the length saturating at `f64::MAX`. The
/// zero vector has length 0 and the `x` direction. Finite for every finite `v`.
pub fn length_and_unit(v: &Vector3<f64>) -> (f64, Vector3<f64>) {
    let plain = v.norm();
    if plain.is_finite() && plain > 1e-150 {
        return (plain, v / plain);
    }
    let m = v.amax();
    if m == 0.0 {
        return (0.0, Vector3::x());
    }
    let s = v / m;
    let l = s.norm();
    ((m * l).min(f64::MAX), s / l)
}

/// The Hessian of `‖v‖` restricted to the directions `keep` (1 or 0 per axis): `(P − n nᵀ)/‖v‖`
/// with `P = diag(keep)`, zero where `1/‖v‖` is not finite (on the set itself, where the
/// gradient is not defined, or so far out that the curvature underflows anyway).
fn curvature(n: &Vector3<f64>, length: f64, keep: [f64; 3]) -> Matrix3<f64> {
    let inv = 1.0 / length;
    if !inv.is_finite() {
        return Matrix3::zeros();
    }
    (Matrix3::from_diagonal(&Vector3::from(keep)) - n * n.transpose()) * inv
}

fn positive(shape: &'static str, name: &'static str, v: f64) -> Result<f64, GeometryError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(GeometryError::InvalidParameter {
            shape,
            name,
            value: v,
            requirement: "positive",
        })
    }
}

/// A solid ball of `radius` centred at the origin of its frame. At the centre, where every
/// direction is nearest, the `x` direction is returned with a zero Hessian.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    radius: f64,
}

impl Sphere {
    /// A sphere; the radius must be positive and finite.
    pub fn new(radius: f64) -> Result<Self, GeometryError> {
        Ok(Self {
            radius: positive("sphere", "radius", radius)?,
        })
    }

    /// Radius.
    pub fn radius(&self) -> f64 {
        self.radius
    }
}

impl DistanceFieldHessian<3> for Sphere {
    fn distance_gradient_hessian(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>, Matrix3<f64>) {
        let (l, n) = length_and_unit(p);
        let h = if l > 0.0 {
            curvature(&n, l, [1.0; 3])
        } else {
            Matrix3::zeros()
        };
        (l - self.radius, n, h)
    }
}

impl DistanceField<3> for Sphere {
    fn distance_and_gradient(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let (d, g, _) = self.distance_gradient_hessian(p);
        (d, g)
    }
}

/// A solid box centred at the origin of its frame with half extents `half` along its axes.
/// Inside, the nearest face decides (ties: the lowest axis); outside, the nearest point of the
/// surface, on a face, an edge or a corner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cuboid {
    half: Vector3<f64>,
}

impl Cuboid {
    /// A box; every half extent must be positive and finite.
    pub fn new(half_extents: Vector3<f64>) -> Result<Self, GeometryError> {
        for (name, v) in ["half_x", "half_y", "half_z"]
            .into_iter()
            .zip(half_extents.iter())
        {
            positive("box", name, *v)?;
        }
        Ok(Self { half: half_extents })
    }

    /// Half extents.
    pub fn half_extents(&self) -> Vector3<f64> {
        self.half
    }
}

impl DistanceFieldHessian<3> for Cuboid {
    fn distance_gradient_hessian(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>, Matrix3<f64>) {
        let sign = p.map(|v| if v < 0.0 { -1.0 } else { 1.0 });
        // How far beyond each pair of faces the point is (negative inside them).
        let q = p.abs() - self.half;
        if q.iter().all(|v| *v <= 0.0) {
            let k = q.imax();
            let mut g = Vector3::zeros();
            g[k] = sign[k];
            return (q[k], g, Matrix3::zeros());
        }
        let out = q.map(|v| v.max(0.0));
        let (l, n) = length_and_unit(&out);
        let keep = q.map(|v| if v > 0.0 { 1.0 } else { 0.0 });
        let h = curvature(&n, l, [keep.x, keep.y, keep.z]);
        // Back from the positive octant to the point's: flip the axes where p < 0.
        let s = Matrix3::from_diagonal(&sign);
        (l, sign.component_mul(&n), s * h * s)
    }
}

impl DistanceField<3> for Cuboid {
    fn distance_and_gradient(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let (d, g, _) = self.distance_gradient_hessian(p);
        (d, g)
    }
}

/// A solid capsule: the points within `radius` of the segment from `−half_length` to
/// `half_length` on the `z` axis of its frame. On the segment, where the gradient is not
/// defined, the `x` direction is returned with a zero Hessian.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    radius: f64,
    half_length: f64,
}

impl Capsule {
    /// A capsule; the radius and the half length of its segment must be positive and finite.
    pub fn new(radius: f64, half_length: f64) -> Result<Self, GeometryError> {
        Ok(Self {
            radius: positive("capsule", "radius", radius)?,
            half_length: positive("capsule", "half_length", half_length)?,
        })
    }

    /// Radius.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Half the length of the segment (the capsule is `2 (half_length + radius)` long).
    pub fn half_length(&self) -> f64 {
        self.half_length
    }
}

impl DistanceFieldHessian<3> for Capsule {
    fn distance_gradient_hessian(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>, Matrix3<f64>) {
        let on_segment = p.z.clamp(-self.half_length, self.half_length);
        let v = Vector3::new(p.x, p.y, p.z - on_segment);
        let (l, n) = length_and_unit(&v);
        // Beside the segment the distance does not change along z; beyond its ends it is a
        // sphere's about the end.
        let keep = if p.z.abs() < self.half_length {
            [1.0, 1.0, 0.0]
        } else {
            [1.0; 3]
        };
        let h = if l > 0.0 {
            curvature(&n, l, keep)
        } else {
            Matrix3::zeros()
        };
        (l - self.radius, n, h)
    }
}

impl DistanceField<3> for Capsule {
    fn distance_and_gradient(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let (d, g, _) = self.distance_gradient_hessian(p);
        (d, g)
    }
}
