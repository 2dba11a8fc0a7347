//! Exact signed distance fields of 2-D primitives (circle, rectangle, triangle, thick circular
//! arc) with analytic gradients and Hessians, and their placement by a rigid transform. They
//! are the ground truth ("GP") of the LASA experiments.
//!
//! Where the gradient is not defined (points with several nearest boundary points: a circle's
//! centre, the medial axis of a polygon), each field returns the one-sided value of one of the
//! nearest features, as documented on the type; at the one point that has no preferred feature
//! at all (the centre of a circle or an arc) it returns a zero gradient and Hessian.

use nalgebra::{Isometry2, Matrix2, Vector2};

use crate::error::GeometryError;
use crate::field::{DistanceField, DistanceFieldHessian};

fn require(
    shape: &'static str,
    name: &'static str,
    value: f64,
    ok: bool,
    requirement: &'static str,
) -> Result<(), GeometryError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(GeometryError::InvalidParameter {
            shape,
            name,
            value,
            requirement,
        })
    }
}

fn require_point(
    shape: &'static str,
    name: &'static str,
    p: &Vector2<f64>,
) -> Result<(), GeometryError> {
    for &c in p.iter() {
        require(shape, name, c, true, "finite coordinates")?;
    }
    Ok(())
}

/// Distance to a point feature `c` at distance `d = ‖p − c‖ > 0` with sign `s`: gradient
/// `s·n`, Hessian `s·(I − n nᵀ)/d`.
fn point_feature(p: &Vector2<f64>, c: &Vector2<f64>, s: f64) -> (f64, Vector2<f64>, Matrix2<f64>) {
    let v = p - c;
    let d = crate::length(v.x, v.y);
    // At the feature, or so near that the curvature 1/d overflows: the value of the feature.
    if d == 0.0 || !(1.0 / d).is_finite() {
        return (0.0, Vector2::zeros(), Matrix2::zeros());
    }
    let n = crate::unit(v.x, v.y, d);
    (
        s * d,
        s * n,
        s * (Matrix2::identity() - n * n.transpose()) / d,
    )
}

/// A disc of radius `radius` around `center`: `Γ(p) = ‖p − c‖ − r`.
///
/// At the centre the gradient and Hessian are returned as zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    center: Vector2<f64>,
    radius: f64,
}

impl Circle {
    /// A disc; the radius must be positive.
    pub fn new(center: Vector2<f64>, radius: f64) -> Result<Self, GeometryError> {
        require_point("circle", "center", &center)?;
        require("circle", "radius", radius, radius > 0.0, "positive")?;
        Ok(Self { center, radius })
    }

    /// The centre.
    pub fn center(&self) -> Vector2<f64> {
        self.center
    }

    /// The radius.
    pub fn radius(&self) -> f64 {
        self.radius
    }
}

impl DistanceField<2> for Circle {
    fn distance_and_gradient(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>) {
        let (d, g, _) = self.distance_gradient_hessian(p);
        (d, g)
    }
}

impl DistanceFieldHessian<2> for Circle {
    fn distance_gradient_hessian(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>, Matrix2<f64>) {
        let (d, g, h) = point_feature(p, &self.center, 1.0);
        (d - self.radius, g, h)
    }
}

/// An axis-aligned rectangle with centre `center` and half side lengths `half_extents`
/// (rotate it with [`Placed2`]).
///
/// On the inside medial axis (the diagonals' parts where two sides are equally near) the
/// gradient of the side in `x` is returned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rectangle {
    center: Vector2<f64>,
    half_extents: Vector2<f64>,
}

impl Rectangle {
    /// A rectangle; both half extents must be positive.
    pub fn new(center: Vector2<f64>, half_extents: Vector2<f64>) -> Result<Self, GeometryError> {
        require_point("rectangle", "center", &center)?;
        for &h in half_extents.iter() {
            require("rectangle", "half_extents", h, h > 0.0, "positive")?;
        }
        Ok(Self {
            center,
            half_extents,
        })
    }

    /// The centre.
    pub fn center(&self) -> Vector2<f64> {
        self.center
    }

    /// The half side lengths.
    pub fn half_extents(&self) -> Vector2<f64> {
        self.half_extents
    }

    /// Which feature is nearest: 0 corner (outside), 1 x-side, 2 y-side (outside), 3 x-side,
    /// 4 y-side (inside), times the quadrant signs.
    #[cfg(test)]
    fn region(&self, p: &Vector2<f64>) -> (u8, bool, bool) {
        let v = p - self.center;
        let q = v.abs() - self.half_extents;
        let kind = match (q.x > 0.0, q.y > 0.0) {
            (true, true) => 0,
            (true, false) => 1,
            (false, true) => 2,
            (false, false) if q.x >= q.y => 3,
            (false, false) => 4,
        };
        (kind, v.x >= 0.0, v.y >= 0.0)
    }
}

fn sign(v: f64) -> f64 {
    if v < 0.0 { -1.0 } else { 1.0 }
}

impl DistanceField<2> for Rectangle {
    fn distance_and_gradient(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>) {
        let (d, g, _) = self.distance_gradient_hessian(p);
        (d, g)
    }
}

impl DistanceFieldHessian<2> for Rectangle {
    fn distance_gradient_hessian(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>, Matrix2<f64>) {
        let v = p - self.center;
        let q = v.abs() - self.half_extents;
        let (sx, sy) = (sign(v.x), sign(v.y));
        if q.x > 0.0 && q.y > 0.0 {
            let corner = Vector2::new(sx * self.half_extents.x, sy * self.half_extents.y);
            return point_feature(&v, &corner, 1.0);
        }
        let zero = Matrix2::zeros();
        if q.x >= q.y {
            (q.x, Vector2::new(sx, 0.0), zero)
        } else {
            (q.y, Vector2::new(0.0, sy), zero)
        }
    }
}

/// A triangle given by its three vertices (either orientation).
///
/// On the inside medial axis the gradient of the first nearest edge (in vertex order) is
/// returned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triangle {
    vertices: [Vector2<f64>; 3],
}

impl Triangle {
    /// A triangle; the vertices must not be collinear.
    pub fn new(a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>) -> Result<Self, GeometryError> {
        for v in [&a, &b, &c] {
            require_point("triangle", "vertex", v)?;
        }
        let area2 = (b - a).perp(&(c - a));
        let scale = (b - a).norm_squared().max((c - a).norm_squared());
        require(
            "triangle",
            "twice the signed area",
            area2,
            area2.abs() > 1e-12 * scale,
            "vertices not collinear",
        )?;
        // Store counter-clockwise so that "left of every edge" means inside.
        let vertices = if area2 > 0.0 { [a, b, c] } else { [a, c, b] };
        Ok(Self { vertices })
    }

    /// The vertices, counter-clockwise.
    pub fn vertices(&self) -> [Vector2<f64>; 3] {
        self.vertices
    }

    /// Nearest edge, the clamped parameter along it and the distance to it.
    fn nearest(&self, p: &Vector2<f64>) -> (usize, f64, f64) {
        let mut best = (0, 0.0, f64::INFINITY);
        for k in 0..3 {
            let a = self.vertices[k];
            let e = self.vertices[(k + 1) % 3] - a;
            let t = ((p - a).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
            let q = p - (a + e * t);
            let d = crate::length(q.x, q.y);
            if d < best.2 {
                best = (k, t, d);
            }
        }
        best
    }

    fn inside(&self, p: &Vector2<f64>) -> bool {
        (0..3).all(|k| {
            let a = self.vertices[k];
            (self.vertices[(k + 1) % 3] - a).perp(&(p - a)) > 0.0
        })
    }

    #[cfg(test)]
    fn region(&self, p: &Vector2<f64>) -> (usize, u8, bool) {
        let (k, t, _) = self.nearest(p);
        let feature = if t <= 0.0 {
            0
        } else if t >= 1.0 {
            2
        } else {
            1
        };
        (k, feature, self.inside(p))
    }
}

impl DistanceField<2> for Triangle {
    fn distance_and_gradient(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>) {
        let (d, g, _) = self.distance_gradient_hessian(p);
        (d, g)
    }
}

impl DistanceFieldHessian<2> for Triangle {
    fn distance_gradient_hessian(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>, Matrix2<f64>) {
        let (k, t, d) = self.nearest(p);
        let s = if self.inside(p) { -1.0 } else { 1.0 };
        let a = self.vertices[k];
        let e = self.vertices[(k + 1) % 3] - a;
        if t > 0.0 && t < 1.0 || d == 0.0 {
            // Edge feature: the gradient is the outward normal (right of a CCW edge).
            let outward = Vector2::new(e.y, -e.x) / e.norm();
            return (s * d, outward, Matrix2::zeros());
        }
        let vertex = if t <= 0.0 { a } else { a + e };
        point_feature(p, &vertex, s)
    }
}

/// A thick circular arc: the points within `half_thickness` of the arc of radius `radius`
/// around `center` that spans the angles `mid_angle ± half_aperture`. It has rounded ends and is
/// concave (its open side faces away from `mid_angle`).
///
/// `Γ(p) = dist(p, arc) − half_thickness`. At the centre the gradient and Hessian are zero; on
/// the outer medial axis (the ray opposite `mid_angle`) the end at the larger angle is nearest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arc {
    center: Vector2<f64>,
    radius: f64,
    half_thickness: f64,
    mid_angle: f64,
    half_aperture: f64,
}

impl Arc {
    /// A thick arc: `0 < half_thickness < radius`, `0 < half_aperture < π`, angles in radians.
    pub fn new(
        center: Vector2<f64>,
        radius: f64,
        half_thickness: f64,
        mid_angle: f64,
        half_aperture: f64,
    ) -> Result<Self, GeometryError> {
        require_point("arc", "center", &center)?;
        require("arc", "radius", radius, radius > 0.0, "positive")?;
        require(
            "arc",
            "half_thickness",
            half_thickness,
            half_thickness > 0.0 && half_thickness < radius,
            "positive and smaller than the radius",
        )?;
        require("arc", "mid_angle", mid_angle, true, "finite")?;
        require(
            "arc",
            "half_aperture",
            half_aperture,
            half_aperture > 0.0 && half_aperture < std::f64::consts::PI,
            "in (0, π)",
        )?;
        Ok(Self {
            center,
            radius,
            half_thickness,
            mid_angle,
            half_aperture,
        })
    }

    /// The end points of the centre-line arc, at `mid_angle − half_aperture` and `+`.
    pub fn end_points(&self) -> [Vector2<f64>; 2] {
        [-1.0, 1.0].map(|s| {
            let a = self.mid_angle + s * self.half_aperture;
            self.center + self.radius * Vector2::new(a.cos(), a.sin())
        })
    }

    /// The centre, radius, half thickness, mid angle and half aperture.
    pub fn parameters(&self) -> (Vector2<f64>, f64, f64, f64, f64) {
        (
            self.center,
            self.radius,
            self.half_thickness,
            self.mid_angle,
            self.half_aperture,
        )
    }

    /// Angle of `v` relative to `mid_angle`, in `(−π, π]`.
    fn relative_angle(&self, v: &Vector2<f64>) -> f64 {
        let a = v.y.atan2(v.x) - self.mid_angle;
        let tau = std::f64::consts::TAU;
        let w = a - tau * (a / tau).round();
        if w <= -std::f64::consts::PI {
            w + tau
        } else {
            w
        }
    }

    #[cfg(test)]
    fn region(&self, p: &Vector2<f64>) -> i8 {
        let v = p - self.center;
        let delta = self.relative_angle(&v);
        if delta.abs() <= self.half_aperture {
            if v.norm() >= self.radius { 1 } else { -1 }
        } else if delta > 0.0 {
            2
        } else {
            -2
        }
    }
}

impl DistanceField<2> for Arc {
    fn distance_and_gradient(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>) {
        let (d, g, _) = self.distance_gradient_hessian(p);
        (d, g)
    }
}

impl DistanceFieldHessian<2> for Arc {
    fn distance_gradient_hessian(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>, Matrix2<f64>) {
        let v = p - self.center;
        let r = crate::length(v.x, v.y);
        if r == 0.0 || !(1.0 / r).is_finite() {
            return (
                self.radius - self.half_thickness,
                Vector2::zeros(),
                Matrix2::zeros(),
            );
        }
        let delta = self.relative_angle(&v);
        if delta.abs() <= self.half_aperture {
            let s = sign(r - self.radius);
            let u = crate::unit(v.x, v.y, r);
            let h = s * (Matrix2::identity() - u * u.transpose()) / r;
            return ((r - self.radius).abs() - self.half_thickness, s * u, h);
        }
        let [low, high] = self.end_points();
        let end = if delta > 0.0 { high } else { low };
        if p == &end {
            // Exactly on an end point (inside the cap): leave along the arc's tangent.
            let a = self.mid_angle + delta.signum() * self.half_aperture;
            let tangent = delta.signum() * Vector2::new(-a.sin(), a.cos());
            return (-self.half_thickness, tangent, Matrix2::zeros());
        }
        let (d, g, h) = point_feature(p, &end, 1.0);
        (d - self.half_thickness, g, h)
    }
}

/// A field placed in the world by a rigid transform: `Γ_world(p) = Γ(world_from_local⁻¹ p)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed2<F> {
    /// The field in its own frame.
    pub field: F,
    /// Pose of the field's frame in the world.
    pub world_from_local: Isometry2<f64>,
}

impl<F> Placed2<F> {
    /// `field` rotated by `angle` (radians, about its frame origin) and then moved by
    /// `translation`.
    pub fn new(field: F, translation: Vector2<f64>, angle: f64) -> Self {
        Self {
            field,
            world_from_local: Isometry2::new(translation, angle),
        }
    }
}

impl<F: DistanceField<2>> DistanceField<2> for Placed2<F> {
    fn distance_and_gradient(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>) {
        let local = self.world_from_local.inverse_transform_point(&(*p).into());
        let (d, g) = self.field.distance_and_gradient(&local.coords);
        (d, self.world_from_local.rotation * g)
    }
}

impl<F: DistanceFieldHessian<2>> DistanceFieldHessian<2> for Placed2<F> {
    fn distance_gradient_hessian(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>, Matrix2<f64>) {
        let local = self.world_from_local.inverse_transform_point(&(*p).into());
        let (d, g, h) = self.field.distance_gradient_hessian(&local.coords);
        let r = self.world_from_local.rotation.to_rotation_matrix();
        (d, r * g, r.matrix() * h * r.matrix().transpose())
    }
}

/// One of the 2-D primitives, for scene configs (dispatch by `match`, no boxing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape2 {
    /// A [`Circle`].
    Circle(Circle),
    /// A [`Rectangle`], possibly rotated.
    Rectangle(Placed2<Rectangle>),
    /// A [`Triangle`].
    Triangle(Triangle),
    /// An [`Arc`].
    Arc(Arc),
}

impl DistanceField<2> for Shape2 {
    fn distance_and_gradient(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>) {
        match self {
            Self::Circle(s) => s.distance_and_gradient(p),
            Self::Rectangle(s) => s.distance_and_gradient(p),
            Self::Triangle(s) => s.distance_and_gradient(p),
            Self::Arc(s) => s.distance_and_gradient(p),
        }
    }
}

impl DistanceFieldHessian<2> for Shape2 {
    fn distance_gradient_hessian(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>, Matrix2<f64>) {
        match self {
            Self::Circle(s) => s.distance_gradient_hessian(p),
            Self::Rectangle(s) => s.distance_gradient_hessian(p),
            Self::Triangle(s) => s.distance_gradient_hessian(p),
            Self::Arc(s) => s.distance_gradient_hessian(p),
        }
    }
}

#[cfg(test)]
mod tests;
