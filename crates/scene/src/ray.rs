//! Rays against a posed scene, by parry's exact ray casts against each primitive (what the
//! simulated depth camera will see).

use nalgebra::{Isometry3, Point3, Unit, UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose as PPose, Rotation, Vector as PVec};
use parry3d_f64::query::Ray;
use parry3d_f64::shape::SharedShape;

use crate::scene::{PosedPart, PosedScene, Solid};

/// The interval of `t` over which `o + t·d` lies in the slab `|x| ≤ h` of one axis, with the
/// outward normal's sign at its entry; `None` when the line misses it.
fn slab(o: f64, d: f64, h: f64) -> Option<(f64, f64, f64)> {
    if d == 0.0 {
        return (o.abs() <= h).then_some((f64::NEG_INFINITY, f64::INFINITY, 0.0));
    }
    let (a, b) = ((-h - o) / d, (h - o) / d);
    // Entering through the face the ray moves away from: −h when it moves up.
    Some(if a < b { (a, b, -1.0) } else { (b, a, 1.0) })
}

/// The interval of `t` over which `o + t·d` lies within `r` of the z axis, with the entry
/// point's outward normal; `None` when the line misses it.
fn round_wall(o: &Vector3<f64>, d: &Vector3<f64>, r: f64) -> Option<(f64, f64, Vector3<f64>)> {
    let a = d.x * d.x + d.y * d.y;
    let b = o.x * d.x + o.y * d.y;
    let c = o.x * o.x + o.y * o.y - r * r;
    if a == 0.0 {
        return (c <= 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY, Vector3::zeros()));
    }
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    // The roots (−b ± √disc) / a, without cancellation: q / a and c / q.
    let q = -(b + b.signum() * disc.sqrt());
    let (t1, t2) = if q == 0.0 {
        (0.0, 0.0)
    } else {
        let (u, v) = (q / a, c / q);
        (u.min(v), u.max(v))
    };
    // The entry's offset from the axis, normalised: divided by `r` it would be off by the
    // root's error over `r`, which a graze from afar on a thin wall makes large.
    let at = o + d * t1;
    Some((t1, t2, Vector3::new(at.x, at.y, 0.0).normalize()))
}

/// The first hit of `o + t·d` (`d` unit) on a ball of radius `r` at `centre`, in `[0, max]`.
fn ball(o: &Vector3<f64>, d: &Vector3<f64>, centre: &Vector3<f64>, r: f64, max: f64) -> Hit {
    let rel = o - centre;
    let c = rel.norm_squared() - r * r;
    if c <= 0.0 {
        return Some((0.0, -d));
    }
    let b = rel.dot(d);
    let disc = b * b - c;
    if b >= 0.0 || disc < 0.0 {
        return None;
    }
    // The nearer root −b − √disc, as c / (−b + √disc).
    let t = c / (-b + disc.sqrt());
    // Normalised, not divided by `r`: see `round_wall`.
    (t <= max).then(|| (t, (rel + d * t).normalize()))
}

/// A hit: the distance along the ray and the outward unit normal there.
type Hit = Option<(f64, Vector3<f64>)>;

/// The first `t ∈ [0, max]` in the intersection of the intervals (each with its entry normal),
/// 0 with normal `−d` when the origin lies inside.
fn enter(intervals: &[Option<(f64, f64, Vector3<f64>)>], d: &Vector3<f64>, max: f64) -> Hit {
    if intervals.iter().any(Option::is_none) {
        return None;
    }
    let (mut t_in, mut t_out, mut normal) = (f64::NEG_INFINITY, f64::INFINITY, -d);
    for (a, b, n) in intervals.iter().copied().flatten() {
        if a > t_in {
            (t_in, normal) = (a, n);
        }
        t_out = t_out.min(b);
    }
    if t_in > t_out || t_out < 0.0 {
        return None;
    }
    if t_in <= 0.0 {
        return Some((0.0, -d));
    }
    (t_in <= max).then_some((t_in, normal))
}

impl Solid {
    /// The first `t ∈ [0, max]` at which `origin + t · dir` (solid frame, `dir` unit) meets the
    /// solid; 0 for an origin inside it.
    pub fn cast_ray(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, max: f64) -> Option<f64> {
        self.cast_ray_and_normal(origin, dir, max).map(|h| h.0)
    }

    /// [`Solid::cast_ray`] with the outward unit normal at the hit (solid frame); `−dir` for
    /// an origin inside. Exact: a box is three slabs, a cylinder a slab and a round wall, both
    /// entered where the last of their intervals begins; a capsule is the union of its
    /// cylinder and its two end balls, entered at the first of them.
    pub fn cast_ray_and_normal(
        &self,
        origin: &Vector3<f64>,
        dir: &Vector3<f64>,
        max: f64,
    ) -> Option<(f64, Vector3<f64>)> {
        let (o, d) = (origin, dir);
        let axis = |i: usize, h: f64| {
            slab(o[i], d[i], h).map(|(a, b, sign)| {
                let mut n = Vector3::zeros();
                n[i] = sign;
                (a, b, n)
            })
        };
        match self {
            Self::Box(b) => {
                let h = b.half_extents();
                enter(&[axis(0, h.x), axis(1, h.y), axis(2, h.z)], d, max)
            }
            Self::Sphere(s) => ball(o, d, &Vector3::zeros(), s.radius(), max),
            Self::Cylinder(c) => enter(
                &[axis(2, c.half_height()), round_wall(o, d, c.radius())],
                d,
                max,
            ),
            Self::Capsule(c) => {
                let (r, l) = (c.radius(), c.half_length());
                let wall = enter(&[axis(2, l), round_wall(o, d, r)], d, max);
                let end = |z: f64| ball(o, d, &Vector3::new(0.0, 0.0, z), r, max);
                [wall, end(l), end(-l)]
                    .into_iter()
                    .flatten()
                    .min_by(|a, b| a.0.total_cmp(&b.0))
            }
        }
    }
}

/// parry's pose of an isometry.
fn parry_pose(pose: &Isometry3<f64>) -> PPose {
    let t = pose.translation.vector;
    let r = pose.rotation.quaternion().coords;
    PPose::from_parts(
        PVec::new(t.x, t.y, t.z),
        Rotation::from_xyzw(r.x, r.y, r.z, r.w),
    )
}

impl Solid {
    /// The radius of the smallest ball about the solid's origin that holds it (m).
    pub fn bounding_radius(&self) -> f64 {
        match self {
            Solid::Box(b) => b.half_extents().norm(),
            Solid::Sphere(s) => s.radius(),
            Solid::Capsule(c) => c.half_length() + c.radius(),
            Solid::Cylinder(c) => c.radius().hypot(c.half_height()),
        }
    }

    /// The solid as a parry shape with its pose in the solid's frame: the identity, but for a
    /// cylinder the turn from our z axis to parry's y axis (+90° about x).
    pub fn parry_shape(&self) -> (Isometry3<f64>, SharedShape) {
        let none = Isometry3::identity();
        match self {
            Solid::Box(b) => {
                let h = b.half_extents();
                (none, SharedShape::cuboid(h.x, h.y, h.z))
            }
            Solid::Sphere(s) => (none, SharedShape::ball(s.radius())),
            Solid::Capsule(c) => (none, SharedShape::capsule_z(c.half_length(), c.radius())),
            Solid::Cylinder(c) => {
                let turn = UnitQuaternion::from_axis_angle(
                    &Vector3::x_axis(),
                    std::f64::consts::FRAC_PI_2,
                );
                (
                    Isometry3::from_parts(Default::default(), turn),
                    SharedShape::cylinder(c.half_height(), c.radius()),
                )
            }
        }
    }
}

impl PosedPart {
    /// The part as a parry shape with its world pose, for exact distance and contact queries
    /// (a cylinder's pose includes the turn from our z axis to parry's y axis).
    pub fn parry_shape(&self) -> (PPose, SharedShape) {
        let (local, shape) = self.solid.parry_shape();
        (parry_pose(&(self.world_from_part * local)), shape)
    }

    /// The part's surface as world-frame triangles (round solids with `segments` around), for
    /// pictures.
    pub fn triangles(&self, segments: u32) -> Vec<[Vector3<f64>; 3]> {
        let (pose, shape) = self.parry_shape();
        let segments = segments.max(3);
        let (vertices, indices) = if let Some(b) = shape.as_cuboid() {
            b.to_trimesh()
        } else if let Some(b) = shape.as_ball() {
            b.to_trimesh(segments, segments / 2)
        } else if let Some(c) = shape.as_cylinder() {
            c.to_trimesh(segments)
        } else if let Some(c) = shape.as_capsule() {
            c.to_trimesh(segments, segments / 2)
        } else {
            return Vec::new();
        };
        let world: Vec<Vector3<f64>> = vertices
            .iter()
            .map(|v| {
                let w = pose.transform_point(*v);
                Vector3::new(w.x, w.y, w.z)
            })
            .collect();
        indices
            .iter()
            .map(|t| t.map(|i| world[i as usize]))
            .collect()
    }

    /// The first `t ∈ [0, max]` at which the world ray meets the part.
    pub(crate) fn cast(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, max: f64) -> Option<f64> {
        self.cast_with_normal(origin, dir, max).map(|h| h.0)
    }

    /// [`PosedPart::cast`] with the outward unit normal there (world frame).
    pub(crate) fn cast_with_normal(
        &self,
        origin: &Vector3<f64>,
        dir: &Vector3<f64>,
        max: f64,
    ) -> Option<(f64, Vector3<f64>)> {
        let o = self
            .world_from_part
            .inverse_transform_point(&Point3::from(*origin));
        let d = self.world_from_part.inverse_transform_vector(dir);
        self.solid
            .cast_ray_and_normal(&o.coords, &d, max)
            .map(|(t, n)| (t, self.world_from_part.rotation * n))
    }
}

impl PosedScene {
    /// Every part as a parry shape with its world pose ([`PosedPart::parry_shape`]), in
    /// [`PosedScene::parts`] order.
    pub fn parry_shapes(&self) -> Vec<(PPose, SharedShape)> {
        self.parts().iter().map(PosedPart::parry_shape).collect()
    }

    /// The first hit of the ray from `origin` along `dir` within `max` (world frame, metres):
    /// the distance along the ray and the index of the part hit (in [`PosedScene::parts`]).
    /// An origin inside a solid hits it at 0. The parts' bounding-volume hierarchy prunes
    /// those whose boxes the ray misses or meets beyond the best hit so far.
    pub fn cast_ray(
        &self,
        origin: &Vector3<f64>,
        dir: &Unit<Vector3<f64>>,
        max: f64,
    ) -> Option<(f64, usize)> {
        if self.parts().is_empty() {
            return None;
        }
        let ray = Ray::new(
            PVec::new(origin.x, origin.y, origin.z),
            PVec::new(dir.x, dir.y, dir.z),
        );
        self.bvh()
            .cast_ray(&ray, max, |leaf, best| {
                self.parts()[leaf as usize].cast(origin, dir, best)
            })
            .map(|(leaf, t)| (t, leaf as usize))
    }

    /// [`PosedScene::cast_ray`] by trying every part in turn: the reference the hierarchy is
    /// tested against.
    pub fn cast_ray_each(
        &self,
        origin: &Vector3<f64>,
        dir: &Unit<Vector3<f64>>,
        max: f64,
    ) -> Option<(f64, usize)> {
        let mut best: Option<(f64, usize)> = None;
        for (k, part) in self.parts().iter().enumerate() {
            let limit = best.map_or(max, |b| b.0);
            if let Some(t) = part.cast(origin, dir, limit)
                && best.is_none_or(|b| t < b.0)
            {
                best = Some((t, k));
            }
        }
        best
    }
}
