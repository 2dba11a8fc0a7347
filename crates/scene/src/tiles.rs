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
        // A box reaching behind the camera's plane: its part nearer than `near` (the closest
        // valid depth) can appear anywhere, unless it lies outside the image's pyramid there;
        // its part beyond `near` is bounded, and cut at `near` by clipping the box's edges.
        let near = self.min_depth;
        // At most the 8 corners and the 12 edges' crossings (no allocation per piece).
        let mut clipped = [Vector3::zeros(); 20];
        let vertices: &[Vector3<f64>] = if z_min <= 1e-9 {
            if self.near_slab_meets(&camera_from_box, &corners, &h, near) {
                return Footprint::Everywhere;
            }
            let mut n = 0;
            for s in 0..8 {
                let a = corners[s];
                if a.z >= near {
                    clipped[n] = a;
                    n += 1;
                }
                for bit in [1, 2, 4] {
                    let b = corners[s | bit];
                    if s & bit == 0 && (a.z - near) * (b.z - near) < 0.0 {
                        clipped[n] = a + (b - a) * ((near - a.z) / (b.z - a.z));
                        n += 1;
                    }
                }
            }
            if n == 0 {
                return Footprint::Unseen;
            }
            &clipped[..n]
        } else {
            &corners
        };
        // The part seen lies in front of the camera and is convex, so its image lies inside
        // the hull of its vertices' images. Pixel u looks through u + ½: keep the pixels whose
        // centres lie in the vertices' range, widened by a millionth of a pixel for rounding.
        let range = |of: &dyn Fn(&Vector3<f64>) -> f64, n: usize| {
            let lo = vertices.iter().map(of).fold(f64::INFINITY, f64::min);
            let hi = vertices.iter().map(of).fold(f64::NEG_INFINITY, f64::max);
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

    /// Whether the box (`camera_from_box`, half extents `h`, its `corners` in the camera's
    /// frame) may meet the image's pyramid between the camera's plane and depth `near`:
    /// `false` only where the two are proven apart, by the box of that slab of the pyramid
    /// against the box along the axes of either (6 of the separating axes of two boxes;
    /// unproven counts as meeting).
    fn near_slab_meets(
        &self,
        camera_from_box: &Isometry3<f64>,
        corners: &[Vector3<f64>; 8],
        h: &Vector3<f64>,
        near: f64,
    ) -> bool {
        let i = &self.intrinsics;
        // Over depths 0 to `near` the pyramid through the image's edges lies in this box.
        let span = |lo: f64, hi: f64| (near * lo.min(0.0), near * hi.max(0.0));
        let (x0, x1) = span(-i.cx / i.fx, (i.width as f64 - i.cx) / i.fx);
        let (y0, y1) = span(-i.cy / i.fy, (i.height as f64 - i.cy) / i.fy);
        let slab_lo = Vector3::new(x0, y0, 0.0);
        let slab_hi = Vector3::new(x1, y1, near);
        let apart = |points: &[Vector3<f64>], lo: &Vector3<f64>, hi: &Vector3<f64>| {
            (0..3)
                .any(|k| points.iter().all(|p| p[k] < lo[k]) || points.iter().all(|p| p[k] > hi[k]))
        };
        let box_from_camera = camera_from_box.inverse();
        let slab_in_box: [Vector3<f64>; 8] = std::array::from_fn(|s| {
            let pick = |bit: usize, k: usize| if s & bit == 0 { slab_lo[k] } else { slab_hi[k] };
            (box_from_camera * Point3::new(pick(1, 0), pick(2, 1), pick(4, 2))).coords
        });
        !(apart(corners, &slab_lo, &slab_hi) || apart(&slab_in_box, &-h, h))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Intrinsics;
    use nalgebra::{Translation3, UnitQuaternion};
    use proptest::prelude::*;

    /// Whether `ray` (camera frame, from the camera's centre) meets the box at a positive
    /// depth: the slab method in the box's frame.
    fn meets(camera_from_box: &Isometry3<f64>, h: &Vector3<f64>, ray: &Vector3<f64>) -> bool {
        let inv = camera_from_box.inverse();
        let o = (inv * Point3::origin()).coords;
        let d = inv.rotation * ray;
        let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
        for k in 0..3 {
            if d[k].abs() < 1e-15 {
                if o[k].abs() > h[k] {
                    return false;
                }
                continue;
            }
            let (a, b) = ((-h[k] - o[k]) / d[k], (h[k] - o[k]) / d[k]);
            lo = lo.max(a.min(b));
            hi = hi.min(a.max(b));
        }
        lo <= hi && hi > 0.0
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]
        /// Every pixel whose ray meets a box (here boxes around the camera, many cut by its
        /// plane, as a rack's tines are by a wrist camera among them) lies in the box's
        /// footprint. (That such boxes get a bounded footprint is the rod's test below.)
        #[test]
        fn a_footprint_holds_every_pixel_that_sees_its_box(
            centre in prop::array::uniform3(-0.6f64..0.6),
            half in prop::array::uniform3(0.002f64..0.3),
            axis in prop::array::uniform3(-1.0f64..1.0),
            angle in 0.0f64..3.1,
        ) {
            let cam = DepthCamera {
                intrinsics: Intrinsics::d435().decimated(8).unwrap(),
                ..DepthCamera::d435(1)
            };
            let rotation = UnitQuaternion::from_scaled_axis(Vector3::from(axis) * angle);
            let camera_from_box =
                Isometry3::from_parts(Translation3::from(Vector3::from(centre)), rotation);
            let h = Vector3::from(half);
            let bounds = PieceBounds { world_from_box: camera_from_box, half_extents: h };
            let footprint = cam.footprint(&Isometry3::identity(), &bounds);
            let i = &cam.intrinsics;
            for v in 0..i.height {
                for u in 0..i.width {
                    if !meets(&camera_from_box, &h, &i.ray(u, v)) {
                        continue;
                    }
                    match &footprint {
                        Footprint::Everywhere => {}
                        Footprint::Unseen => prop_assert!(false, "pixel ({u}, {v}) sees an unseen box"),
                        Footprint::Pixels { u: us, v: vs } => prop_assert!(
                            (us.0..=us.1).contains(&u) && (vs.0..=vs.1).contains(&v),
                            "pixel ({u}, {v}) outside {us:?} × {vs:?}"
                        ),
                    }
                }
            }
        }
    }

    /// A thin rod cut by the camera's plane 30 cm to its side cannot be seen near the
    /// camera: its footprint is the part beyond the nearest valid depth, not the whole image.
    #[test]
    fn a_rod_cut_by_the_camera_plane_beside_the_camera_is_bounded() {
        let cam = DepthCamera::d435(1);
        let rod = PieceBounds {
            world_from_box: Isometry3::translation(0.3, 0.0, 0.0),
            half_extents: Vector3::new(0.002, 0.002, 0.5),
        };
        match cam.footprint(&Isometry3::identity(), &rod) {
            Footprint::Pixels { u, v } => {
                // Seen from depth 0.11 m to 0.5 m at x = 0.3 m: right of the centre only.
                let cx = cam.intrinsics.cx;
                assert!(u.0 as f64 > cx, "{u:?} (cx {cx})");
                assert!(v.1 - v.0 < cam.intrinsics.height);
            }
            _ => panic!("the rod's footprint should be bounded"),
        }
        // The same rod through the camera's centre may be met at any depth: everywhere.
        let through = PieceBounds {
            world_from_box: Isometry3::identity(),
            ..rod
        };
        assert!(matches!(
            cam.footprint(&Isometry3::identity(), &through),
            Footprint::Everywhere
        ));
    }
}
