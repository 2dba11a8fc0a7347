//! A simulated pinhole depth camera: depth by exact ray casts against any [`RayTarget`] (the
//! posed scene, the robot's own links), with a seeded noise model of a stereo depth camera.
//!
//! Camera frame: `z` along the optical axis, `x` to the right of the image, `y` down. Depth is
//! the `z` coordinate of the point seen, as depth cameras report it; 0 marks an invalid pixel.

use nalgebra::{Isometry3, Point3, Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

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
pub trait RayTarget: Sync {
    /// The distance along the ray to the first hit and the outward normal there.
    fn first_hit(
        &self,
        origin: &Vector3<f64>,
        dir: &Unit<Vector3<f64>>,
        max: f64,
    ) -> Option<(f64, Vector3<f64>)>;
}

impl RayTarget for PosedScene {
    /// The hit through the parts' hierarchy; the normal is the hit part's distance gradient,
    /// exact on its faces (at an edge, one face's).
    fn first_hit(
        &self,
        origin: &Vector3<f64>,
        dir: &Unit<Vector3<f64>>,
        max: f64,
    ) -> Option<(f64, Vector3<f64>)> {
        let (t, k) = self.cast_ray(origin, dir, max)?;
        let at = origin + dir.into_inner() * t;
        let (_, g, _) = self.parts()[k].distance_gradient_hessian(&at);
        Some((t, g))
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

    fn check(&self) -> Result<(), CameraError> {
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

    /// One depth frame from `world_from_camera` of everything in `targets` (the nearest hit
    /// over all of them); `frame` indexes the frame in its sequence for the noise. Rows are
    /// cast in parallel, each with its own noise stream, so the image does not depend on the
    /// number of threads.
    pub fn render(
        &self,
        world_from_camera: &Isometry3<f64>,
        targets: &[&dyn RayTarget],
        frame: u64,
    ) -> Result<DepthImage, CameraError> {
        self.render_with(world_from_camera, targets, None, frame)
    }

    /// What the camera sees of `targets` that never move relative to it (the hand it is
    /// mounted on, the fingers): each pixel's first hit in the camera frame, cast once from
    /// `world_from_camera` at any pose where they are placed. A frame rendered with it
    /// ([`DepthCamera::render_with`]) gets those hits for free.
    pub fn fixed_image(
        &self,
        world_from_camera: &Isometry3<f64>,
        targets: &[&dyn RayTarget],
        label: u8,
    ) -> Result<FixedImage, CameraError> {
        self.check()?;
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        let origin = world_from_camera.translation.vector;
        let inverse = world_from_camera.rotation.inverse();
        let hits = (0..w * h)
            .map(|i| {
                let ray = self.intrinsics.ray(i % w, i / w);
                let dir = Unit::new_normalize(world_from_camera.rotation * ray);
                let max_t = self.max_depth * ray.norm();
                targets
                    .iter()
                    .filter_map(|t| t.first_hit(&origin, &dir, max_t))
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .map(|(t, n)| (t, inverse * n))
            })
            .collect();
        Ok(FixedImage {
            intrinsics: self.intrinsics,
            hits,
            label,
        })
    }

    /// [`DepthCamera::render`] with the hits of a [`FixedImage`] (of this camera) among the
    /// targets, seen as its `label`.
    pub fn render_with(
        &self,
        world_from_camera: &Isometry3<f64>,
        targets: &[&dyn RayTarget],
        fixed: Option<&FixedImage>,
        frame: u64,
    ) -> Result<DepthImage, CameraError> {
        self.check()?;
        if fixed.is_some_and(|f| f.intrinsics != self.intrinsics) {
            return Err(CameraError::Parameter(
                "the fixed image was taken with other intrinsics".into(),
            ));
        }
        let finite = world_from_camera
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite())
            && world_from_camera
                .rotation
                .coords
                .iter()
                .all(|v| v.is_finite());
        if !finite {
            return Err(CameraError::NonFinitePose);
        }
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        let mut depth = vec![0.0; w * h];
        let mut seen = vec![NOTHING; w * h];
        depth
            .par_chunks_mut(w)
            .zip(seen.par_chunks_mut(w))
            .enumerate()
            .for_each(|(v, (row, row_seen))| {
                let fixed_row = fixed.map(|f| (&f.hits[v * w..(v + 1) * w], f.label));
                self.render_row(
                    world_from_camera,
                    targets,
                    fixed_row,
                    frame,
                    v,
                    row,
                    row_seen,
                );
            });
        Ok(DepthImage {
            intrinsics: self.intrinsics,
            depth,
            seen,
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn render_row(
        &self,
        world_from_camera: &Isometry3<f64>,
        targets: &[&dyn RayTarget],
        fixed: Option<(&[FixedHit], u8)>,
        frame: u64,
        v: usize,
        row: &mut [f64],
        row_seen: &mut [u8],
    ) {
        let mut rng = self.noise.map(|n| {
            let mut r =
                ChaCha8Rng::seed_from_u64(n.seed ^ frame.wrapping_mul(0x9E37_79B9_7F4A_7C15));
            r.set_stream(v as u64);
            r
        });
        let origin = world_from_camera.translation.vector;
        let cos_max = self.max_incidence.cos();
        for (u, (d, s)) in row.iter_mut().zip(row_seen.iter_mut()).enumerate() {
            let ray = self.intrinsics.ray(u, v);
            let dir = Unit::new_normalize(world_from_camera.rotation * ray);
            // A hit at depth z lies at distance z · |ray| along the unit direction.
            let max_t = self.max_depth * ray.norm();
            let mut best: Option<(f64, Vector3<f64>, usize)> = fixed.and_then(|(hits, label)| {
                hits[u].and_then(|(t, n)| {
                    (t <= max_t).then(|| (t, world_from_camera.rotation * n, usize::from(label)))
                })
            });
            for (k, target) in targets.iter().enumerate() {
                let limit = best.map_or(max_t, |b| b.0);
                if let Some((t, n)) = target.first_hit(&origin, &dir, limit)
                    && best.is_none_or(|b| t < b.0)
                {
                    best = Some((t, n, k));
                }
            }
            // Draw the noise for every pixel, valid or not, so one pixel's validity does not
            // shift the next one's noise.
            let draws = rng.as_mut().map(|r| {
                let g: f64 = r.sample(StandardNormal);
                let drop: f64 = r.random();
                (g, drop)
            });
            let Some((t, normal, k)) = best else {
                continue;
            };
            let z = t / ray.norm();
            let facing = -normal.dot(&dir);
            if z < self.min_depth || facing < cos_max {
                continue;
            }
            let mut z_out = z;
            if let (Some(n), Some((g, drop))) = (&self.noise, draws) {
                if drop < n.dropout {
                    continue;
                }
                z_out += g * n.sigma_at_1m * z * z;
                if n.quantum > 0.0 {
                    z_out = (z_out / n.quantum).round() * n.quantum;
                }
                if z_out < self.min_depth || z_out > self.max_depth {
                    continue;
                }
            }
            *d = z_out;
            *s = u8::try_from(k).unwrap_or(NOTHING - 1);
        }
    }
}

/// The first hit of every pixel on what is rigid with the camera, in the camera frame
/// ([`DepthCamera::fixed_image`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FixedImage {
    intrinsics: Intrinsics,
    hits: Vec<FixedHit>,
    label: u8,
}

/// One pixel of a [`FixedImage`]: the distance along its ray and the normal (camera frame).
type FixedHit = Option<(f64, Vector3<f64>)>;

impl FixedImage {
    /// Pixels that see something of it.
    pub fn covered(&self) -> usize {
        self.hits.iter().filter(|h| h.is_some()).count()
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
