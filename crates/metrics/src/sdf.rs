//! How well a learned distance field matches an exact one: value errors overall and near the
//! surface, Eikonal and gradient-angle errors, and the Hausdorff distance of the zero level sets.

use contour::ContourBuilder;
use fields::{DistanceField, Vector};
use nalgebra::Vector2;

use crate::MetricError;

/// Errors of a learned field against ground truth at validation points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SdfErrors {
    /// Validation points.
    pub points: usize,
    /// Points with `|Γ_true| < band`.
    pub band_points: usize,
    /// Mean absolute value error over all points.
    pub mae: f64,
    /// Largest absolute value error.
    pub max_error: f64,
    /// Mean absolute value error in the band.
    pub band_mae: f64,
    /// Largest absolute value error in the band.
    pub band_max_error: f64,
    /// Mean of `|‖∇Γ‖ − 1|` over all points.
    pub eikonal_mean: f64,
    /// Largest `|‖∇Γ‖ − 1|`.
    pub eikonal_max: f64,
    /// Mean angle between learned and true gradients, in degrees (points where either gradient
    /// vanishes are left out).
    pub angle_mean_deg: f64,
    /// 95th percentile of that angle, in degrees.
    pub angle_p95_deg: f64,
}

/// Compares `learned` with `truth` at `points`; `band` is the half-width of the near-surface band.
///
/// Fails on an empty point set, a non-positive band, a non-finite point or a learned value that
/// is not finite (the point's index is named).
pub fn sdf_errors<const D: usize>(
    learned: &impl DistanceField<D>,
    truth: &impl DistanceField<D>,
    points: &[Vector<D>],
    band: f64,
) -> Result<SdfErrors, MetricError> {
    if points.is_empty() {
        return Err(MetricError::TooShort {
            what: "sdf errors",
            needed: 1,
            found: 0,
        });
    }
    if !(band.is_finite() && band > 0.0) {
        return Err(MetricError::InvalidConfig(
            "band must be finite and positive",
        ));
    }
    let (mut sum, mut max, mut bsum, mut bmax, mut bcount) = (0.0, 0.0f64, 0.0, 0.0f64, 0);
    let (mut eik_sum, mut eik_max) = (0.0, 0.0f64);
    let mut angles = Vec::with_capacity(points.len());
    for (index, p) in points.iter().enumerate() {
        let (v, g) = learned.distance_and_gradient(p);
        let (t, tg) = truth.distance_and_gradient(p);
        let finite = p
            .iter()
            .chain(g.iter())
            .chain(tg.iter())
            .all(|x| x.is_finite());
        if !(finite && v.is_finite() && t.is_finite()) {
            return Err(MetricError::NonFinite {
                what: "sdf errors",
                index,
            });
        }
        let e = (v - t).abs();
        sum += e;
        max = max.max(e);
        if t.abs() < band {
            bsum += e;
            bmax = bmax.max(e);
            bcount += 1;
        }
        let eik = (g.norm() - 1.0).abs();
        eik_sum += eik;
        eik_max = eik_max.max(eik);
        let (gn, tn) = (g.norm(), tg.norm());
        if gn > 1e-12 && tn > 1e-12 {
            let c = (g.dot(&tg) / (gn * tn)).clamp(-1.0, 1.0);
            angles.push(c.acos().to_degrees());
        }
    }
    let n = points.len() as f64;
    if angles.is_empty() {
        return Err(MetricError::NoDefinedSamples {
            what: "gradient angle",
            reason: "every gradient vanishes",
        });
    }
    angles.sort_by(f64::total_cmp);
    let angle_p95_deg = angles[((angles.len() - 1) as f64 * 0.95).round() as usize];
    let angle_mean_deg = angles.iter().sum::<f64>() / angles.len() as f64;
    Ok(SdfErrors {
        points: points.len(),
        band_points: bcount,
        mae: sum / n,
        max_error: max,
        band_mae: if bcount > 0 {
            bsum / bcount as f64
        } else {
            0.0
        },
        band_max_error: bmax,
        eikonal_mean: eik_sum / n,
        eikonal_max: eik_max,
        angle_mean_deg,
        angle_p95_deg,
    })
}

/// A square grid over a 2-D box, for level sets and pictures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid2 {
    /// Lower corner.
    pub lower: Vector2<f64>,
    /// Upper corner.
    pub upper: Vector2<f64>,
    /// Samples per axis (≥ 2).
    pub resolution: usize,
}

impl Grid2 {
    fn check(&self) -> Result<(), MetricError> {
        let ok = self.resolution >= 2
            && (0..2).all(|k| {
                self.lower[k].is_finite()
                    && self.upper[k].is_finite()
                    && self.lower[k] < self.upper[k]
            });
        if ok {
            Ok(())
        } else {
            Err(MetricError::InvalidConfig(
                "grid needs resolution ≥ 2 and lower < upper",
            ))
        }
    }

    /// The grid spacing per axis.
    pub fn step(&self) -> Vector2<f64> {
        (self.upper - self.lower) / (self.resolution - 1) as f64
    }

    /// The grid point `(i, j)` (column `i` along x, row `j` along y).
    pub fn point(&self, i: usize, j: usize) -> Vector2<f64> {
        self.lower + self.step().component_mul(&Vector2::new(i as f64, j as f64))
    }
}

/// The level set `Γ = level` of a 2-D field as polylines, by marching squares on `grid` with
/// linear interpolation along the cell edges.
///
/// Where the sublevel set `Γ ≤ level` reaches the edge of the grid, the polylines run along the
/// edge there; choose the grid so that it contains the sublevel set.
pub fn level_set(
    field: &impl DistanceField<2>,
    grid: &Grid2,
    level: f64,
) -> Result<Vec<Vec<Vector2<f64>>>, MetricError> {
    grid.check()?;
    let r = grid.resolution;
    let mut values = Vec::with_capacity(r * r);
    for j in 0..r {
        for i in 0..r {
            let v = field.distance(&grid.point(i, j));
            if !v.is_finite() {
                return Err(MetricError::NonFinite {
                    what: "level set",
                    index: j * r + i,
                });
            }
            // Negated: the crate encloses values above the threshold and treats the outside of
            // the grid as below it, so the enclosed region must be the (bounded) inside.
            values.push(-v);
        }
    }
    let h = grid.step();
    // The contour crate places value `i` at `origin + (i + ½) step`.
    let lines = ContourBuilder::new(r, r, true)
        .x_origin(grid.lower.x - 0.5 * h.x)
        .y_origin(grid.lower.y - 0.5 * h.y)
        .x_step(h.x)
        .y_step(h.y)
        .lines(&values, &[-level])
        .map_err(|_| MetricError::InvalidConfig("marching squares rejected the grid"))?;
    Ok(lines
        .iter()
        .flat_map(|line| line.geometry().0.iter())
        .map(|ls| ls.0.iter().map(|c| Vector2::new(c.x, c.y)).collect())
        .collect())
}

fn distance_to_polylines(p: &Vector2<f64>, lines: &[Vec<Vector2<f64>>]) -> f64 {
    let mut best = f64::INFINITY;
    for line in lines {
        for w in line.windows(2) {
            let (a, b) = (w[0], w[1]);
            let ab = b - a;
            let len2 = ab.norm_squared();
            let t = if len2 > 0.0 {
                ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            best = best.min((p - (a + t * ab)).norm());
        }
        if line.len() == 1 {
            best = best.min((p - line[0]).norm());
        }
    }
    best
}

/// The Hausdorff distance between the zero level sets of `learned` and of the exact signed
/// distance field `truth`, both extracted on `grid`.
///
/// The learned-to-true half uses `|Γ_true|` at the learned contour's vertices (exact because
/// `truth` is a true distance); the true contour's vertices are first projected onto the true
/// surface by one step `p − Γ ∇Γ`. Fails if either zero set is empty on the grid.
pub fn zero_set_hausdorff(
    learned: &impl DistanceField<2>,
    truth: &impl DistanceField<2>,
    grid: &Grid2,
) -> Result<f64, MetricError> {
    let ours = level_set(learned, grid, 0.0)?;
    let theirs = level_set(truth, grid, 0.0)?;
    if ours.iter().all(Vec::is_empty) || theirs.iter().all(Vec::is_empty) {
        return Err(MetricError::NoDefinedSamples {
            what: "zero-set Hausdorff distance",
            reason: "a field has no zero crossing on the grid",
        });
    }
    let mut h = 0.0f64;
    for p in ours.iter().flatten() {
        h = h.max(truth.distance(p).abs());
    }
    for p in theirs.iter().flatten() {
        let (d, g) = truth.distance_and_gradient(p);
        let on = p - d * g;
        h = h.max(distance_to_polylines(&on, &ours));
    }
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use fields::Circle;

    /// A circle SDF scaled by `k` and offset by `c`: a hand-checkable imperfect field.
    struct Warped {
        circle: Circle,
        k: f64,
        c: f64,
    }

    impl DistanceField<2> for Warped {
        fn distance_and_gradient(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>) {
            let (d, g) = self.circle.distance_and_gradient(p);
            (self.k * d + self.c, self.k * g)
        }
    }

    fn grid() -> Grid2 {
        Grid2 {
            lower: Vector2::new(-1.0, -1.0),
            upper: Vector2::new(1.0, 1.0),
            resolution: 201,
        }
    }

    #[test]
    fn errors_of_a_scaled_and_shifted_circle_are_the_analytic_ones() {
        let circle = Circle::new(Vector2::zeros(), 0.5).unwrap();
        let warped = Warped {
            circle,
            k: 1.1,
            c: 0.02,
        };
        // Points on the ring r = 0.55 (d = 0.05): error |0.1·0.05 + 0.02| = 0.025, Eikonal 0.1,
        // angle 0.
        let points: Vec<_> = (0..100)
            .map(|i| {
                let a = i as f64 * 0.0628;
                0.55 * Vector2::new(a.cos(), a.sin())
            })
            .collect();
        let e = sdf_errors(&warped, &circle, &points, 0.1).unwrap();
        assert_eq!((e.points, e.band_points), (100, 100));
        assert!((e.mae - 0.025).abs() < 1e-12 && (e.band_max_error - 0.025).abs() < 1e-12);
        assert!((e.eikonal_mean - 0.1).abs() < 1e-12);
        assert!(e.angle_mean_deg.abs() < 1e-5);
        // The zero set of the warped field is the circle r = 0.5 − 0.02/1.1.
        let h = zero_set_hausdorff(&warped, &circle, &grid()).unwrap();
        assert!((h - 0.02 / 1.1).abs() < 2e-4, "{h}");
        // A field against itself: the contour interpolation error only.
        assert!(zero_set_hausdorff(&circle, &circle, &grid()).unwrap() < 2e-4);
    }

    #[test]
    fn level_sets_lie_on_the_circle() {
        let circle = Circle::new(Vector2::new(0.1, -0.2), 0.4).unwrap();
        let lines = level_set(&circle, &grid(), 0.1).unwrap();
        let count: usize = lines.iter().map(Vec::len).sum();
        assert!(count > 100);
        for p in lines.iter().flatten() {
            assert!((circle.distance(p) - 0.1).abs() < 1e-4, "{p:?}");
        }
    }

    #[test]
    fn degenerate_inputs_are_errors() {
        let circle = Circle::new(Vector2::zeros(), 0.5).unwrap();
        assert!(sdf_errors(&circle, &circle, &[], 0.1).is_err());
        assert!(sdf_errors(&circle, &circle, &[Vector2::zeros()], 0.0).is_err());
        assert!(sdf_errors(&circle, &circle, &[Vector2::new(f64::NAN, 0.0)], 0.1).is_err());
        let far = Circle::new(Vector2::new(10.0, 10.0), 0.5).unwrap();
        assert!(matches!(
            zero_set_hausdorff(&far, &circle, &grid()),
            Err(MetricError::NoDefinedSamples { .. })
        ));
        // A field whose gradient vanishes everywhere has no defined gradient angle.
        let flat = Warped {
            circle,
            k: 0.0,
            c: 0.3,
        };
        assert!(matches!(
            sdf_errors(&flat, &circle, &[Vector2::new(0.7, 0.0)], 0.1),
            Err(MetricError::NoDefinedSamples {
                what: "gradient angle",
                ..
            })
        ));
        let mut bad = grid();
        bad.resolution = 1;
        assert!(level_set(&circle, &bad, 0.0).is_err());
    }
}
