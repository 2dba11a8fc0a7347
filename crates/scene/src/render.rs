//! Rendering a frame: each pixel's ray against its tile's pieces, the hits known before the
//! frame, the incidence and range limits, and the noise, rows in parallel.

use nalgebra::{Isometry3, Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

use crate::camera::{CameraError, DepthCamera, DepthImage, NOTHING, RayTarget};
use crate::raster::FixedImage;
use crate::tiles::{Bins, TILE};

impl DepthCamera {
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
