//! The camera's per-frame sorting of its targets' pieces into tiles of the image: where each
//! piece's box can appear, and per tile the pieces nearest first (decision 0020, "How a frame
//! is cast").

use nalgebra::{Isometry3, Point3, Vector3};

use crate::camera::{DepthCamera, PieceBounds, RayTarget};

/// Side (pixels) of the square tiles of the image that a camera sorts its targets' pieces
/// into, once per frame.
pub const TILE: usize = 8;

/// Where a box can appear in an image.
pub(crate) enum Footprint {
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
pub(crate) struct Candidate {
    pub(crate) bound: f64,
    pub(crate) target: usize,
    pub(crate) piece: usize,
}

/// Per tile (row-major), the pieces its rays may meet, nearest bound first.
pub(crate) struct Bins {
    cols: usize,
    starts: Vec<usize>,
    items: Vec<Candidate>,
}

impl Bins {
    pub(crate) fn tile(&self, tx: usize, ty: usize) -> &[Candidate] {
        let i = ty * self.cols + tx;
        &self.items[self.starts[i]..self.starts[i + 1]]
    }
}

impl DepthCamera {
    /// Where in the image a box can be seen: no pixel whose ray meets the box (within the
    /// camera's range) lies outside its footprint.
    pub(crate) fn footprint(
        &self,
        camera_from_world: &Isometry3<f64>,
        bounds: &PieceBounds,
    ) -> Footprint {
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
    pub(crate) fn bins(
        &self,
        world_from_camera: &Isometry3<f64>,
        targets: &[&dyn RayTarget],
    ) -> Bins {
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
}
