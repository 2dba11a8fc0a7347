//! Hits known before a frame is cast: what is rigid with the camera, cast once, and convex
//! polyhedra rasterised from their triangles (decision 0020, "How a frame is cast").

use nalgebra::{Isometry3, Unit, Vector3};

use crate::camera::{CameraError, DepthCamera, Intrinsics, RayTarget};

impl DepthCamera {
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
}

/// Hits known before a frame is cast, per pixel in the camera frame: what is rigid with the
/// camera ([`DepthCamera::fixed_image`]) or convex pieces rasterised for this frame
/// ([`DepthCamera::convex_image`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FixedImage {
    pub(crate) intrinsics: Intrinsics,
    /// Distance along each pixel's ray to its hit; `+∞` for none.
    pub(crate) t: Vec<f64>,
    /// Each pixel's normal, as an index into `normals`.
    pub(crate) face: Vec<u32>,
    /// Outward unit normals (camera frame).
    pub(crate) normals: Vec<Vector3<f64>>,
    pub(crate) label: u8,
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
            let (corners, count) = clip_in_front(&tri.map(|k| p.vertices[k as usize]), eps);
            let polygon = &corners[..count];
            if polygon.len() < 3 {
                continue;
            }
            let mut projected = [(0.0, 0.0); 4];
            for (to, from) in projected.iter_mut().zip(polygon) {
                *to = pixel(from);
            }
            let projected = &projected[..count];
            let mut normal = None;
            self.fill(projected, |image, u, v| {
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
/// the faces sharing the edge meet there exactly. At most 4 corners: the array and how many
/// are used, so the per-face work of a frame allocates nothing.
fn clip_in_front(triangle: &[Vector3<f64>; 3], eps: f64) -> ([Vector3<f64>; 4], usize) {
    let mut out = [Vector3::zeros(); 4];
    let mut count = 0;
    let mut push = |x: Vector3<f64>| {
        out[count] = x;
        count += 1;
    };
    for k in 0..3 {
        let (a, b) = (triangle[k], triangle[(k + 1) % 3]);
        if a.z >= eps {
            push(a);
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
            push(x);
        }
    }
    (out, count)
}
