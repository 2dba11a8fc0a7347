//! Rays against a posed scene, by parry's exact ray casts against each primitive (what the
//! simulated depth camera will see).

use nalgebra::{Isometry3, Point3, Unit, UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose as PPose, Rotation, Vector as PVec};
use parry3d_f64::query::{Ray, RayCast};
use parry3d_f64::shape::{self, SharedShape};

use crate::scene::{PosedPart, PosedScene, Solid};

/// parry's cylinders stand along y, ours along z: this rotation (−90° about x) takes ours to
/// theirs.
fn z_to_y(v: &Vector3<f64>) -> PVec {
    PVec::new(v.x, v.z, -v.y)
}

impl Solid {
    /// The first `t ∈ [0, max]` at which `origin + t · dir` (solid frame, `dir` unit) meets the
    /// solid; 0 for an origin inside it.
    pub fn cast_ray(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, max: f64) -> Option<f64> {
        let plain = |o: &Vector3<f64>, d: &Vector3<f64>| {
            Ray::new(PVec::new(o.x, o.y, o.z), PVec::new(d.x, d.y, d.z))
        };
        match self {
            Self::Box(b) => {
                let h = b.half_extents();
                shape::Cuboid::new(PVec::new(h.x, h.y, h.z)).cast_local_ray(
                    &plain(origin, dir),
                    max,
                    true,
                )
            }
            Self::Sphere(s) => {
                shape::Ball::new(s.radius()).cast_local_ray(&plain(origin, dir), max, true)
            }
            Self::Capsule(c) => shape::Capsule::new_z(c.half_length(), c.radius()).cast_local_ray(
                &plain(origin, dir),
                max,
                true,
            ),
            Self::Cylinder(c) => shape::Cylinder::new(c.half_height(), c.radius()).cast_local_ray(
                &Ray::new(z_to_y(origin), z_to_y(dir)),
                max,
                true,
            ),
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

impl PosedPart {
    /// The part as a parry shape with its world pose, for exact distance and contact queries
    /// (a cylinder's pose includes the turn from our z axis to parry's y axis).
    pub fn parry_shape(&self) -> (PPose, SharedShape) {
        let at = |pose: &Isometry3<f64>| parry_pose(pose);
        match self.solid {
            Solid::Box(b) => {
                let h = b.half_extents();
                (
                    at(&self.world_from_part),
                    SharedShape::cuboid(h.x, h.y, h.z),
                )
            }
            Solid::Sphere(s) => (at(&self.world_from_part), SharedShape::ball(s.radius())),
            Solid::Capsule(c) => (
                at(&self.world_from_part),
                SharedShape::capsule_z(c.half_length(), c.radius()),
            ),
            Solid::Cylinder(c) => {
                // parry's y axis to ours, z: +90° about x.
                let turn = UnitQuaternion::from_axis_angle(
                    &Vector3::x_axis(),
                    std::f64::consts::FRAC_PI_2,
                );
                let pose = self.world_from_part * Isometry3::from_parts(Default::default(), turn);
                (
                    at(&pose),
                    SharedShape::cylinder(c.half_height(), c.radius()),
                )
            }
        }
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
    fn cast(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, max: f64) -> Option<f64> {
        let o = self
            .world_from_part
            .inverse_transform_point(&Point3::from(*origin));
        let d = self.world_from_part.inverse_transform_vector(dir);
        self.solid.cast_ray(&o.coords, &d, max)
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
