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
        self.render_with(world_from_camera, targets, &[], frame)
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
        let mut image = FixedImage::empty(self.intrinsics, label);
        for i in 0..w * h {
            let ray = self.intrinsics.ray(i % w, i / w);
            let dir = Unit::new_normalize(world_from_camera.rotation * ray);
            let max_t = self.max_depth * ray.norm();
            if let Some((t, n)) = targets
                .iter()
                .filter_map(|t| t.first_hit(&origin, &dir, max_t))
                .min_by(|a, b| a.0.total_cmp(&b.0))
            {
                image.normals.push(inverse * n);
                image.t[i] = t;
                image.face[i] = (image.normals.len() - 1) as u32;
            }
        }
        Ok(image)
    }

    /// The hits of convex polyhedra, rasterised: each is its vertices in the camera frame
    /// and the triangles of its boundary. A pixel whose centre falls in the image of a face
    /// that looks towards the camera meets the face's plane there, and the nearest such hit
    /// is the pixel's (exact for a convex polyhedron: its front faces tile its image). Faces
    /// reaching behind the camera are clipped where no pixel can see what is cut away. A
    /// polyhedron with the camera inside it (or on its surface) cannot be rasterised; its
    /// index is returned, for it to be cast as rays instead.
    pub fn convex_image(
        &self,
        polyhedra: &[ConvexFaces<'_>],
        label: u8,
    ) -> Result<(FixedImage, Vec<usize>), CameraError> {
        self.check()?;
        let mut image = FixedImage::empty(self.intrinsics, label);
        let mut behind = Vec::new();
        for (k, p) in polyhedra.iter().enumerate() {
            if !image.add_convex(p, self.max_depth) {
                behind.push(k);
            }
        }
        Ok((image, behind))
    }

    /// [`DepthCamera::render`] with the hits of [`FixedImage`]s (of this camera) among the
    /// targets, each seen as its `label`.
    pub fn render_with(
        &self,
        world_from_camera: &Isometry3<f64>,
        targets: &[&dyn RayTarget],
        fixed: &[&FixedImage],
        frame: u64,
    ) -> Result<DepthImage, CameraError> {
        self.check()?;
        if fixed.iter().any(|f| f.intrinsics != self.intrinsics) {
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
        let bins = self.bins(world_from_camera, targets);
        let mut depth = vec![0.0; w * h];
        let mut seen = vec![NOTHING; w * h];
        depth
            .par_chunks_mut(w)
            .zip(seen.par_chunks_mut(w))
            .enumerate()
            .for_each(|(v, (row, row_seen))| {
                self.render_row(
                    world_from_camera,
                    targets,
                    &bins,
                    fixed,
                    frame,
                    v,
                    (row, row_seen),
                );
            });
        Ok(DepthImage {
            intrinsics: self.intrinsics,
            depth,
            seen,
        })
    }

    /// Where in the image a box can be seen: no pixel whose ray meets the box (within the
    /// camera's range) lies outside its footprint.
    fn footprint(&self, camera_from_world: &Isometry3<f64>, bounds: &PieceBounds) -> Footprint {
        let i = &self.intrinsics;
        let camera_from_box = camera_from_world * bounds.world_from_box;
        let h = bounds.half_extents;
        let corners: [Vector3<f64>; 8] = std::array::from_fn(|s| {
            let sign = |bit: usize| if s & bit == 0 { -1.0 } else { 1.0 };
            (camera_from_box * Point3::new(sign(1) * h.x, sign(2) * h.y, sign(4) * h.z)).coords
        });
        if !corners.iter().all(|c| c.iter().all(|v| v.is_finite())) {
            return Footprint::Everywhere;
        }
        let z_min = corners.iter().map(|c| c.z).fold(f64::INFINITY, f64::min);
        let z_max = corners
            .iter()
            .map(|c| c.z)
            .fold(f64::NEG_INFINITY, f64::max);
        // Rays see only z > 0, and nothing valid beyond the largest depth.
        if z_max <= 0.0 || z_min > self.max_depth {
            return Footprint::Unseen;
        }
        // A box reaching behind the camera's plane has no bounded image.
        if z_min <= 1e-9 {
            return Footprint::Everywhere;
        }
        // The box lies in front of the camera, so its image lies inside the hull of its
        // corners' images. Pixel u looks through u + ½: keep the pixels whose centres lie in
        // the corners' range, widened by a millionth of a pixel for rounding.
        let range = |of: &dyn Fn(&Vector3<f64>) -> f64, n: usize| {
            let lo = corners.iter().map(of).fold(f64::INFINITY, f64::min);
            let hi = corners.iter().map(of).fold(f64::NEG_INFINITY, f64::max);
            let first = (lo - 0.5 - 1e-6).ceil().max(0.0);
            let last = (hi - 0.5 + 1e-6).floor().min(n as f64 - 1.0);
            (first <= last).then_some((first as usize, last as usize))
        };
        let us = range(&|c| i.fx * c.x / c.z + i.cx, i.width);
        let vs = range(&|c| i.fy * c.y / c.z + i.cy, i.height);
        match (us, vs) {
            (Some(u), Some(v)) => Footprint::Pixels { u, v },
            _ => Footprint::Unseen,
        }
    }

    /// The pieces of `targets` sorted into the image's tiles, each tile's nearest first.
    fn bins(&self, world_from_camera: &Isometry3<f64>, targets: &[&dyn RayTarget]) -> Bins {
        let cols = self.intrinsics.width.div_ceil(TILE);
        let rows = self.intrinsics.height.div_ceil(TILE);
        let camera_from_world = world_from_camera.inverse();
        let origin = world_from_camera.translation.vector;
        let all = ((0, cols - 1), (0, rows - 1));
        let mut spans: Vec<(Candidate, TileSpan)> = Vec::new();
        for (t, target) in targets.iter().enumerate() {
            for k in 0..target.pieces() {
                let (bound, tiles) = match target.piece_bounds(k) {
                    None => (0.0, all),
                    Some(b) => match self.footprint(&camera_from_world, &b) {
                        Footprint::Unseen => continue,
                        Footprint::Everywhere => (b.distance_from(&origin), all),
                        Footprint::Pixels { u, v } => (
                            b.distance_from(&origin),
                            ((u.0 / TILE, u.1 / TILE), (v.0 / TILE, v.1 / TILE)),
                        ),
                    },
                };
                spans.push((
                    Candidate {
                        bound,
                        target: t,
                        piece: k,
                    },
                    tiles,
                ));
            }
        }
        let each_tile = |tiles: &TileSpan, f: &mut dyn FnMut(usize)| {
            for ty in tiles.1.0..=tiles.1.1 {
                for tx in tiles.0.0..=tiles.0.1 {
                    f(ty * cols + tx);
                }
            }
        };
        let mut starts = vec![0usize; cols * rows + 1];
        for (_, tiles) in &spans {
            each_tile(tiles, &mut |i| starts[i + 1] += 1);
        }
        for i in 0..cols * rows {
            starts[i + 1] += starts[i];
        }
        let mut next = starts.clone();
        let placeholder = Candidate {
            bound: 0.0,
            target: 0,
            piece: 0,
        };
        let mut items = vec![placeholder; starts[cols * rows]];
        for (c, tiles) in &spans {
            each_tile(tiles, &mut |i| {
                items[next[i]] = *c;
                next[i] += 1;
            });
        }
        for i in 0..cols * rows {
            // Stable, so equally near pieces keep the targets' order.
            items[starts[i]..starts[i + 1]].sort_by(|a, b| a.bound.total_cmp(&b.bound));
        }
        Bins {
            cols,
            starts,
            items,
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn render_row(
        &self,
        world_from_camera: &Isometry3<f64>,
        targets: &[&dyn RayTarget],
        bins: &Bins,
        fixed: &[&FixedImage],
        frame: u64,
        v: usize,
        (row, row_seen): (&mut [f64], &mut [u8]),
    ) {
        let mut rng = self.noise.map(|n| {
            let mut r =
                ChaCha8Rng::seed_from_u64(n.seed ^ frame.wrapping_mul(0x9E37_79B9_7F4A_7C15));
            r.set_stream(v as u64);
            r
        });
        let origin = world_from_camera.translation.vector;
        let cos_max = self.max_incidence.cos();
        let w = row.len();
        for (u, (d, s)) in row.iter_mut().zip(row_seen.iter_mut()).enumerate() {
            let ray = self.intrinsics.ray(u, v);
            let dir = Unit::new_normalize(world_from_camera.rotation * ray);
            // A hit at depth z lies at distance z · |ray| along the unit direction.
            let max_t = self.max_depth * ray.norm();
            let mut best: Option<(f64, Vector3<f64>, usize)> = None;
            for f in fixed {
                let i = v * w + u;
                let t = f.t[i];
                if t <= max_t && best.is_none_or(|b| t < b.0) {
                    let n = world_from_camera.rotation * f.normals[f.face[i] as usize];
                    best = Some((t, n, usize::from(f.label)));
                }
            }
            for c in bins.tile(u / TILE, v / TILE) {
                let limit = best.map_or(max_t, |b| b.0);
                // No point of the piece is nearer than its bound, nor are the ones after it.
                if c.bound > limit {
                    break;
                }
                if let Some((t, n)) = targets[c.target].piece_hit(c.piece, &origin, &dir, limit)
                    && best.is_none_or(|b| t < b.0)
                {
                    best = Some((t, n, c.target));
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

/// Side (pixels) of the square tiles of the image that a camera sorts its targets' pieces
/// into, once per frame.
pub const TILE: usize = 8;

/// Where a box can appear in an image.
enum Footprint {
    /// Nowhere: behind the camera or beyond its range.
    Unseen,
    /// Anywhere: it reaches behind the camera's plane (or is not finite).
    Everywhere,
    /// Only at pixels in these column and row ranges (inclusive).
    Pixels {
        u: (usize, usize),
        v: (usize, usize),
    },
}

/// The tiles a piece may be seen in: inclusive column and row ranges.
type TileSpan = ((usize, usize), (usize, usize));

/// A piece one tile's rays are cast against, with a lower bound on its distance.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    bound: f64,
    target: usize,
    piece: usize,
}

/// Per tile (row-major), the pieces its rays may meet, nearest bound first.
struct Bins {
    cols: usize,
    starts: Vec<usize>,
    items: Vec<Candidate>,
}

impl Bins {
    fn tile(&self, tx: usize, ty: usize) -> &[Candidate] {
        let i = ty * self.cols + tx;
        &self.items[self.starts[i]..self.starts[i + 1]]
    }
}

/// Hits known before a frame is cast, per pixel in the camera frame: what is rigid with the
/// camera ([`DepthCamera::fixed_image`]) or convex pieces rasterised for this frame
/// ([`DepthCamera::convex_image`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FixedImage {
    intrinsics: Intrinsics,
    /// Distance along each pixel's ray to its hit; `+∞` for none.
    t: Vec<f64>,
    /// Each pixel's normal, as an index into `normals`.
    face: Vec<u32>,
    /// Outward unit normals (camera frame).
    normals: Vec<Vector3<f64>>,
    label: u8,
}

/// A convex polyhedron for [`DepthCamera::convex_image`]: its vertices in the camera frame and
/// the triangles of its boundary (indices into `vertices`, either winding).
#[derive(Debug, Clone, Copy)]
pub struct ConvexFaces<'a> {
    /// Vertices, camera frame.
    pub vertices: &'a [Vector3<f64>],
    /// Boundary triangles.
    pub triangles: &'a [[u32; 3]],
}

impl FixedImage {
    fn empty(intrinsics: Intrinsics, label: u8) -> Self {
        let n = intrinsics.width * intrinsics.height;
        Self {
            intrinsics,
            t: vec![f64::INFINITY; n],
            face: vec![0; n],
            normals: Vec::new(),
            label,
        }
    }

    /// Pixels that see something of it.
    pub fn covered(&self) -> usize {
        self.t.iter().filter(|t| t.is_finite()).count()
    }

    /// Rasterises one convex polyhedron (see [`DepthCamera::convex_image`]); `false`, adding
    /// nothing, when the camera is inside it or on its surface.
    ///
    /// Faces reaching behind the camera are clipped at the plane `z = ε`, with `ε` small
    /// enough that no pixel can see the part clipped away: a point at depth `z` seen through
    /// a pixel lies within `z · |ray|` of the camera, and no point of the polyhedron is nearer
    /// than `δ`, the largest distance of the camera outside one of its face planes; so
    /// `ε = δ / (2 |ray|_max)`.
    fn add_convex(&mut self, p: &ConvexFaces<'_>, max_depth: f64) -> bool {
        let i = self.intrinsics;
        if p.vertices.is_empty() || p.triangles.is_empty() {
            return true;
        }
        if !p.vertices.iter().all(|v| v.iter().all(|c| c.is_finite())) {
            return false;
        }
        let inside = p.vertices.iter().sum::<Vector3<f64>>() / p.vertices.len() as f64;
        // Each face's outward unit normal and offset (n · x = offset on its plane); the
        // camera, at the origin, is outside the faces with a negative offset.
        let planes: Vec<Option<(Vector3<f64>, f64)>> = p
            .triangles
            .iter()
            .map(|tri| {
                let [a, b, c] = tri.map(|k| p.vertices[k as usize]);
                let n = (b - a).cross(&(c - a));
                let len = n.norm();
                (len > 0.0).then(|| {
                    let n = n / len;
                    let n = if n.dot(&(a - inside)) < 0.0 { -n } else { n };
                    (n, n.dot(&a))
                })
            })
            .collect();
        let gap = planes
            .iter()
            .flatten()
            .map(|(_, offset)| -offset)
            .fold(f64::NEG_INFINITY, f64::max);
        if gap <= 1e-12 {
            return false;
        }
        let z_min = p.vertices.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
        if z_min > max_depth {
            return true;
        }
        let corners = [
            (0, 0),
            (i.width - 1, 0),
            (0, i.height - 1),
            (i.width - 1, i.height - 1),
        ];
        let ray_max = corners
            .iter()
            .map(|(u, v)| i.ray(*u, *v).norm())
            .fold(0.0, f64::max);
        let eps = 0.5 * gap / ray_max;
        let pixel = |v: &Vector3<f64>| (i.fx * v.x / v.z + i.cx, i.fy * v.y / v.z + i.cy);
        for (tri, plane) in p.triangles.iter().zip(&planes) {
            let Some((n, offset)) = *plane else {
                continue;
            };
            // Only faces that look towards the camera, and not edge-on.
            if offset > -1e-12 {
                continue;
            }
            let polygon = clip_in_front(&tri.map(|k| p.vertices[k as usize]), eps);
            if polygon.len() < 3 {
                continue;
            }
            let projected: Vec<(f64, f64)> = polygon.iter().map(pixel).collect();
            let mut normal = None;
            self.fill(&projected, |image, u, v| {
                let ray = i.ray(u, v);
                let depth = offset / n.dot(&ray);
                let t = depth * ray.norm();
                let k = v * i.width + u;
                if depth > 0.0 && t < image.t[k] {
                    let face = *normal.get_or_insert_with(|| {
                        image.normals.push(n);
                        (image.normals.len() - 1) as u32
                    });
                    image.t[k] = t;
                    image.face[k] = face;
                }
            });
        }
        true
    }

    /// Calls `at` for every pixel whose centre lies in the convex polygon (pixel coordinates),
    /// row by row. A centre within 1e-7 px outside an edge counts as inside, and each edge's
    /// crossing of a row is computed from its end points in one order, so two faces that
    /// share an edge leave no pixel between them.
    fn fill(&mut self, polygon: &[(f64, f64)], mut at: impl FnMut(&mut Self, usize, usize)) {
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        let y_lo = polygon.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let y_hi = polygon
            .iter()
            .map(|p| p.1)
            .fold(f64::NEG_INFINITY, f64::max);
        let first = (y_lo - 0.5 - 1e-7).ceil().max(0.0);
        let last = (y_hi - 0.5 + 1e-7).floor().min(h as f64 - 1.0);
        if first > last {
            return;
        }
        for v in first as usize..=last as usize {
            let y = v as f64 + 0.5;
            let (mut x_lo, mut x_hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for (k, a) in polygon.iter().enumerate() {
                let b = polygon[(k + 1) % polygon.len()];
                let (p, q) = if (a.1, a.0) <= (b.1, b.0) {
                    (*a, b)
                } else {
                    (b, *a)
                };
                if y < p.1 - 1e-7 || y > q.1 + 1e-7 {
                    continue;
                }
                let xs = if q.1 - p.1 > 0.0 {
                    let s = ((y - p.1) / (q.1 - p.1)).clamp(0.0, 1.0);
                    let x = p.0 + s * (q.0 - p.0);
                    (x, x)
                } else {
                    (p.0.min(q.0), p.0.max(q.0))
                };
                x_lo = x_lo.min(xs.0);
                x_hi = x_hi.max(xs.1);
            }
            let u_first = (x_lo - 0.5 - 1e-7).ceil().max(0.0);
            let u_last = (x_hi - 0.5 + 1e-7).floor().min(w as f64 - 1.0);
            if u_first > u_last {
                continue;
            }
            for u in u_first as usize..=u_last as usize {
                at(self, u, v);
            }
        }
    }
}

/// The part of a triangle (camera frame) at depth `z ≥ eps`, as a convex polygon; each point
/// where an edge crosses the plane is computed from the edge's end points in one order, so
/// the faces sharing the edge meet there exactly.
fn clip_in_front(triangle: &[Vector3<f64>; 3], eps: f64) -> Vec<Vector3<f64>> {
    let mut out = Vec::with_capacity(4);
    for k in 0..3 {
        let (a, b) = (triangle[k], triangle[(k + 1) % 3]);
        if a.z >= eps {
            out.push(a);
        }
        if (a.z >= eps) != (b.z >= eps) {
            let (p, q) = if (a.x, a.y, a.z) <= (b.x, b.y, b.z) {
                (a, b)
            } else {
                (b, a)
            };
            let s = (eps - p.z) / (q.z - p.z);
            let mut x = p + (q - p) * s;
            x.z = eps;
            out.push(x);
        }
    }
    out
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
