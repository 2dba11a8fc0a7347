//! Rigorous lower bounds of the link fields: per-cell minima over each link box and its faces,
//! and the links' bounding spheres (decision 0010's amendment).

use nalgebra::{Point3, Vector3};
use sdf_bp::BernsteinSdf;

/// Cells per axis of a link box's faces in [`Bound`] (the interior has half as many).
const FACE_CELLS: usize = 8;

/// Cells per axis of a link box's interior in [`Bound`].
const INTERIOR_CELLS: usize = FACE_CELLS / 2;

/// A rigorous lower bound of one link's field from a grid of cells over its box and its
/// faces. A Bernstein polynomial lies between the smallest and largest of its coefficients,
/// and its restriction to a cell has coefficients of its own (de Casteljau subdivision,
/// `sdf_bp::subdivide`), so each cell stores the smallest of those. Outside the box the field
/// is `Γ(c) + ‖y − c‖` with `c` the nearest box point, which lies on a face: there the bound is
/// `‖y − c‖` plus the face cell's minimum (the face's restriction is a 2-D polynomial of the
/// face's weights); inside, the interior cell's minimum. Cells are `FACE_CELLS²` per face and
/// `INTERIOR_CELLS³` inside; every minimum is lowered by a rounding allowance. Much tighter
/// than the smallest weight of the whole box (decision 0010's amendment): the exact cloud
/// search evaluates a link's field only where this bound is below its best distance.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Bound {
    pub(super) lower: Vector3<f64>,
    pub(super) upper: Vector3<f64>,
    /// `FACE_CELLS / size` per axis: box coordinates to face-cell coordinates.
    pub(super) cell_scale: Vector3<f64>,
    /// Face `2k + side` (axis `k`, `side` 0 at the lower corner), cell `(i, j)` over the other
    /// two axes in increasing order: `faces[(2k + side)·F² + i·F + j]`.
    pub(super) faces: Vec<f64>,
    /// Interior cell `(i, j, k)`: `interior[(i·I + j)·I + k]`.
    pub(super) interior: Vec<f64>,
    /// The box's centre (link frame) and half its diagonal: its bounding sphere.
    pub(super) centre: Point3<f64>,
    pub(super) radius: f64,
    /// The smallest cell minimum, face or interior: a bound of the field on the whole box.
    pub(super) floor: f64,
    /// The smallest face-cell minimum: outside the box the field is at least this plus the
    /// distance to the box.
    pub(super) face_floor: f64,
}

impl Bound {
    pub(super) fn of(field: &BernsteinSdf<3>) -> Self {
        let n = field.n();
        let w = field.weights();
        // Rounding allowance: each restricted coefficient is a convex combination of the
        // weights computed in a few dozen operations.
        let scale = w.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let allowance = 1e-12 * scale;
        let mut faces = Vec::with_capacity(6 * FACE_CELLS * FACE_CELLS);
        let mut slice = vec![0.0; n * n];
        for k in 0..3 {
            let (p, q) = other_axes(k);
            for at in [0, n - 1] {
                // The face's restriction: the weights with index `at` along axis k.
                for i in 0..n {
                    for j in 0..n {
                        let mut index = [0; 3];
                        (index[k], index[p], index[q]) = (at, i, j);
                        slice[i * n + j] = w[(index[0] * n + index[1]) * n + index[2]];
                    }
                }
                faces.extend(sdf_bp::subdivide::cell_minima(&slice, n, 2, FACE_CELLS));
            }
        }
        let mut interior = sdf_bp::subdivide::cell_minima(w, n, 3, INTERIOR_CELLS);
        for v in faces.iter_mut().chain(interior.iter_mut()) {
            *v -= allowance;
        }
        let (lower, upper) = (field.lower(), field.upper());
        let face_floor = faces.iter().fold(f64::INFINITY, |m, &v| m.min(v));
        let floor = interior.iter().fold(face_floor, |m, &v| m.min(v));
        Self {
            lower,
            upper,
            cell_scale: (upper - lower).map(|s| FACE_CELLS as f64 / s),
            faces,
            interior,
            centre: Point3::from((lower + upper) / 2.0),
            radius: (upper - lower).norm() / 2.0,
            floor,
            face_floor,
        }
    }

    /// A lower bound of the field at `y` (link coordinates).
    #[inline]
    pub(super) fn at(&self, y: &Vector3<f64>) -> f64 {
        let c = y.zip_zip_map(&self.lower, &self.upper, |v, l, u| v.clamp(l, u));
        let d = (y - c).norm();
        // Face-cell coordinates of c, each in 0..FACE_CELLS.
        let u = (c - self.lower).component_mul(&self.cell_scale);
        let cell: [usize; 3] = std::array::from_fn(|k| (u[k] as usize).min(FACE_CELLS - 1));
        let floor = if d > 0.0 {
            // c lies on every face y is clamped to; each face's cell bounds Γ(c).
            let mut best = f64::NEG_INFINITY;
            for k in 0..3 {
                let side = if y[k] < self.lower[k] {
                    0
                } else if y[k] > self.upper[k] {
                    1
                } else {
                    continue;
                };
                let (p, q) = other_axes(k);
                let (i, j) = (cell[p], cell[q]);
                best = best
                    .max(self.faces[(2 * k + side) * FACE_CELLS * FACE_CELLS + i * FACE_CELLS + j]);
            }
            best
        } else {
            let [i, j, k] = cell.map(|v| v / (FACE_CELLS / INTERIOR_CELLS));
            self.interior[(i * INTERIOR_CELLS + j) * INTERIOR_CELLS + k]
        };
        d + floor
    }
}

/// The two axes other than `k`, in increasing order (a face's cell grid is over them).
fn other_axes(k: usize) -> (usize, usize) {
    match k {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

/// A link's bounding sphere in the base frame for one configuration, with the floor of its
/// field: `Γ(x) ≥ max(‖x − centre‖ − radius, 0) + floor`. Outside the box `Γ = P(c) + ‖y − c‖`
/// with `‖y − c‖ ≥ ‖y − centre‖ − radius` and `P(c) ≥ floor`; inside, `Γ ≥ floor`. Cheaper
/// than [`Bound::at`] (no change of frame), so the cloud searches try it first.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sphere {
    pub(super) centre: Point3<f64>,
    pub(super) radius: f64,
    pub(super) floor: f64,
}

impl Sphere {
    pub(super) const NONE: Self = Self {
        centre: Point3::new(0.0, 0.0, 0.0),
        radius: 0.0,
        floor: f64::NEG_INFINITY,
    };

    #[inline]
    pub(crate) fn at(&self, x: &Point3<f64>) -> f64 {
        ((x - self.centre).norm() - self.radius).max(0.0) + self.floor
    }
}
