//! A simulated pinhole depth camera: depth by exact ray casts against any [`RayTarget`] (the
//! posed scene, the robot's own links), with a seeded noise model of a stereo depth camera.
//!
//! Camera frame: `z` along the optical axis, `x` to the right of the image, `y` down. Depth is
//! the `z` coordinate of the point seen, as depth cameras report it; 0 marks an invalid pixel.

use nalgebra::{Isometry3, Point3, Unit, Vector3};

use crate::scene::PosedScene;

/// What can be wrong with a camera or a frame request.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CameraError {
    /// Intrinsics, ranges or noise parameters out of their domain.
    #[error("camera: {0}")]
    Parameter(String),
    /// The camera's pose is not finite.
    #[error("the camera pose is not finite")]
    NonFinitePose,
}

/// Something rays can hit: the first hit of a ray within `max`, with the outward unit normal
/// there. The ray's origin and direction are in the world frame, `dir` of unit length.
///
/// A target may come in pieces, each inside a box ([`RayTarget::piece_bounds`]): a camera then
/// sorts the pieces into tiles of the image once per frame ([`TILE`] pixels square), and casts
/// each pixel's ray only against the pieces whose boxes its tile sees, nearest first. The
/// first hit of the target must be the nearest of its pieces' first hits, and each piece must
/// lie inside its box. A target of one piece without a box (the default) is cast against every
/// ray.
pub trait RayTarget: Sync {
    /// The distance along the ray to the first hit and the outward normal there.
    fn first_hit(
        &self,
        origin: &Vector3<f64>,
        dir: &Unit<Vector3<f64>>,
        max: f64,
    ) -> Option<(f64, Vector3<f64>)>;

    /// How many pieces the target comes in.
    fn pieces(&self) -> usize {
        1
    }

    /// A box (world frame) that piece `k` lies inside, or `None` when it has none.
    fn piece_bounds(&self, _k: usize) -> Option<PieceBounds> {
        None
    }

    /// The first hit of the ray on piece `k` ([`RayTarget::first_hit`] for a target of one
    /// piece).
    fn piece_hit(
        &self,
        _k: usize,
        origin: &Vector3<f64>,
        dir: &Unit<Vector3<f64>>,
        max: f64,
    ) -> Option<(f64, Vector3<f64>)> {
        self.first_hit(origin, dir, max)
    }
}

/// A box in the world, centred on its frame's origin: what a piece of a [`RayTarget`] lies in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PieceBounds {
    /// `world_from_box`.
    pub world_from_box: Isometry3<f64>,
    /// Half the box's extents along its axes.
    pub half_extents: Vector3<f64>,
}

impl PieceBounds {
    /// An axis-aligned box from its corners (world frame).
    pub fn aligned(min: &Vector3<f64>, max: &Vector3<f64>) -> Self {
        Self {
            world_from_box: Isometry3::translation(
                (min.x + max.x) / 2.0,
                (min.y + max.y) / 2.0,
                (min.z + max.z) / 2.0,
            ),
            half_extents: (max - min) / 2.0,
        }
    }

    /// The distance from a world point to the box (0 inside): no point of the box is nearer.
    pub fn distance_from(&self, p: &Vector3<f64>) -> f64 {
        let local = self
            .world_from_box
            .inverse_transform_point(&Point3::from(*p));
        (local.coords.abs() - self.half_extents)
            .map(|v| v.max(0.0))
            .norm()
    }
}

impl RayTarget for PosedScene {
    /// The hit through the parts' hierarchy, with the normal of the face it enters by.
    fn first_hit(
        &self,
        origin: &Vector3<f64>,
        dir: &Unit<Vector3<f64>>,
        max: f64,
    ) -> Option<(f64, Vector3<f64>)> {
        let (t, k) = self.cast_ray(origin, dir, max)?;
        self.parts()[k].cast_with_normal(origin, dir, t)
    }

    /// One piece per part.
    fn pieces(&self) -> usize {
        self.parts().len()
    }

    /// The part's own box, posed with it.
    fn piece_bounds(&self, k: usize) -> Option<PieceBounds> {
        let part = &self.parts()[k];
        Some(PieceBounds {
            world_from_box: part.world_from_part,
            half_extents: part.solid.local_half_extents(),
        })
    }

    fn piece_hit(
        &self,
        k: usize,
        origin: &Vector3<f64>,
        dir: &Unit<Vector3<f64>>,
        max: f64,
    ) -> Option<(f64, Vector3<f64>)> {
        self.parts()[k].cast_with_normal(origin, dir, max)
    }
}

impl<F> RayTarget for F
where
    F: Fn(&Vector3<f64>, &Unit<Vector3<f64>>, f64) -> Option<(f64, Vector3<f64>)> + Sync,
{
    fn first_hit(
        &self,
        origin: &Vector3<f64>,
        dir: &Unit<Vector3<f64>>,
        max: f64,
    ) -> Option<(f64, Vector3<f64>)> {
        self(origin, dir, max)
    }
}

/// Pinhole intrinsics in pixels; pixel `(u, v)` looks through its centre `(u + ½, v + ½)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Focal length along `x` (pixels).
    pub fx: f64,
    /// Focal length along `y` (pixels).
    pub fy: f64,
    /// Principal point, `x` (pixels).
    pub cx: f64,
    /// Principal point, `y` (pixels).
    pub cy: f64,
}

impl Intrinsics {
    /// A centred camera with these fields of view (full angles, rad).
    pub fn from_fov(
        width: usize,
        height: usize,
        hfov: f64,
        vfov: f64,
    ) -> Result<Self, CameraError> {
        let ok = |a: f64| a.is_finite() && a > 0.0 && a < std::f64::consts::PI;
        if width == 0 || height == 0 || !ok(hfov) || !ok(vfov) {
            return Err(CameraError::Parameter(format!(
                "a {width} × {height} image with fields of view {hfov} × {vfov} rad"
            )));
        }
        Ok(Self {
            width,
            height,
            fx: width as f64 / 2.0 / (hfov / 2.0).tan(),
            fy: height as f64 / 2.0 / (vfov / 2.0).tan(),
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
        })
    }

    /// A RealSense D435's depth stream: 87° × 58°, 848 × 480.
    pub fn d435() -> Self {
        let deg = std::f64::consts::PI / 180.0;
        Self::from_fov(848, 480, 87.0 * deg, 58.0 * deg).expect("valid by construction")
    }

    /// The same field of view at `1 / factor` the resolution (the D435's decimation filter:
    /// 4 gives 212 × 120).
    pub fn decimated(&self, factor: usize) -> Result<Self, CameraError> {
        if factor == 0 || !self.width.is_multiple_of(factor) || !self.height.is_multiple_of(factor)
        {
            return Err(CameraError::Parameter(format!(
                "decimation by {factor} of a {} × {} image",
                self.width, self.height
            )));
        }
        let f = factor as f64;
        Ok(Self {
            width: self.width / factor,
            height: self.height / factor,
            fx: self.fx / f,
            fy: self.fy / f,
            cx: self.cx / f,
            cy: self.cy / f,
        })
    }

    /// The ray through pixel `(u, v)` in the camera frame, scaled to depth 1 (`z = 1`).
    pub fn ray(&self, u: usize, v: usize) -> Vector3<f64> {
        Vector3::new(
            (u as f64 + 0.5 - self.cx) / self.fx,
            (v as f64 + 0.5 - self.cy) / self.fy,
            1.0,
        )
    }
}

/// A stereo depth camera's errors, seeded: Gaussian depth noise with standard deviation
/// `sigma_at_1m · z²` (disparity noise of a fixed number of pixels becomes depth noise growing
/// with the square of the depth), independent dropout of pixels, and depth quantised to
/// `quantum`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthNoise {
    /// Standard deviation at 1 m (m); at depth `z` it is `sigma_at_1m · z²`.
    pub sigma_at_1m: f64,
    /// Probability that a valid pixel is reported invalid.
    pub dropout: f64,
    /// Depth unit (m) the reported depths are rounded to; 0 for none.
    pub quantum: f64,
    /// Seed of the noise; frame `k` of a sequence draws from `seed` and `k`.
    pub seed: u64,
}

impl DepthNoise {
    /// D435-like: 2.5 mm at 1 m (0.6 mm at 0.5 m), 1 % dropout, 0.1 mm depth unit.
    pub fn d435(seed: u64) -> Self {
        Self {
            sigma_at_1m: 0.0025,
            dropout: 0.01,
            quantum: 1e-4,
            seed,
        }
    }
}

/// A depth camera: intrinsics, the valid depth range, the incidence beyond which a surface
/// returns nothing, and optionally noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthCamera {
    /// Intrinsics.
    pub intrinsics: Intrinsics,
    /// Nearest valid depth (m): nearer surfaces give invalid pixels.
    pub min_depth: f64,
    /// Farthest valid depth (m).
    pub max_depth: f64,
    /// Largest angle (rad) between the ray back to the camera and the surface normal that
    /// still returns a depth (grazing surfaces return nothing).
    pub max_incidence: f64,
    /// The noise model; `None` for exact depths.
    pub noise: Option<DepthNoise>,
}

impl DepthCamera {
    /// A D435 at full resolution: 0.11 m to 3 m, nothing beyond 80° incidence, D435 noise.
    pub fn d435(seed: u64) -> Self {
        Self {
            intrinsics: Intrinsics::d435(),
            min_depth: 0.11,
            max_depth: 3.0,
            max_incidence: 80f64.to_radians(),
            noise: Some(DepthNoise::d435(seed)),
        }
    }

    pub(crate) fn check(&self) -> Result<(), CameraError> {
        let i = &self.intrinsics;
        let positive = [i.fx, i.fy, self.min_depth, self.max_depth];
        let mut ok = i.width > 0
            && i.height > 0
            && positive.iter().all(|v| v.is_finite() && *v > 0.0)
            && i.cx.is_finite()
            && i.cy.is_finite()
            && self.min_depth < self.max_depth
            && self.max_incidence > 0.0
            && self.max_incidence <= std::f64::consts::FRAC_PI_2;
        if let Some(n) = &self.noise {
            ok &= n.sigma_at_1m.is_finite()
                && n.sigma_at_1m >= 0.0
                && (0.0..1.0).contains(&n.dropout)
                && n.quantum.is_finite()
                && n.quantum >= 0.0;
        }
        if ok {
            Ok(())
        } else {
            Err(CameraError::Parameter(format!("{self:?}")))
        }
    }
}

/// The `seen` value of a pixel without a valid depth.
pub const NOTHING: u8 = u8::MAX;

/// A depth frame: depths (m, row-major, 0 for invalid) and, per pixel, which target was seen.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    /// The intrinsics it was taken with.
    pub intrinsics: Intrinsics,
    /// Depth per pixel, row-major; 0 where invalid.
    pub depth: Vec<f64>,
    /// Index in the `targets` of [`DepthCamera::render`] of what each pixel saw, or
    /// [`NOTHING`].
    pub seen: Vec<u8>,
}

impl DepthImage {
    /// How many pixels have a depth.
    pub fn valid(&self) -> usize {
        self.depth.iter().filter(|d| **d > 0.0).count()
    }

    /// The valid pixels as world points (`world_from_camera` as rendered), row by row, with
    /// what each saw.
    pub fn points(&self, world_from_camera: &Isometry3<f64>) -> Vec<(Point3<f64>, u8)> {
        let w = self.intrinsics.width;
        self.depth
            .iter()
            .zip(&self.seen)
            .enumerate()
            .filter(|(_, (d, _))| **d > 0.0)
            .map(|(i, (d, s))| {
                let local = self.intrinsics.ray(i % w, i / w) * *d;
                (world_from_camera * Point3::from(local), *s)
            })
            .collect()
    }
}
