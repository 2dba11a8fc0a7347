//! Bernstein coefficients of a polynomial restricted to a sub-box (de Casteljau subdivision),
//! and the bounds they give: on any box a Bernstein polynomial lies between its smallest and
//! largest coefficient, so the coefficients of the restriction bound it on the sub-box.

use crate::basis::MAX_BASIS;

/// Rewrites the `n` coefficients `c` (degree `n − 1`, on `[0, 1]`) as those of the same
/// polynomial on `[a, b]`, reparametrised to `[0, 1]` (`0 ≤ a ≤ b ≤ 1`; `a = b` gives the
/// constant `P(a)`). Two de Casteljau passes: the left part at `b`, then the right part of that
/// at `a / b`. Every coefficient stays a convex combination of the old ones.
pub(crate) fn restrict_axis(c: &mut [f64], a: f64, b: f64) {
    let m = c.len().saturating_sub(1);
    // Left part at t = b: c[j] ← β₀⁽ʲ⁾(b).
    for r in 1..=m {
        for j in (r..=m).rev() {
            c[j] = (1.0 - b) * c[j - 1] + b * c[j];
        }
    }
    if b > 0.0 && a > 0.0 {
        // Right part at t = a / b: c[j] ← βⱼ⁽ᵐ⁻ʲ⁾(t).
        let t = (a / b).min(1.0);
        for r in 1..=m {
            for j in 0..=(m - r) {
                c[j] = (1.0 - t) * c[j] + t * c[j + 1];
            }
        }
    }
}

/// Restricts a tensor of coefficients (`n` per axis, `intervals.len()` axes, the last axis
/// fastest) to the sub-box `∏ [aₖ, bₖ]` of the unit box, in place.
///
/// # Panics
/// If `coefficients.len() != n^axes` or `n > MAX_BASIS` (callers own their layouts).
pub fn restrict(coefficients: &mut [f64], n: usize, intervals: &[(f64, f64)]) {
    for (k, &interval) in intervals.iter().enumerate() {
        restrict_one(coefficients, n, intervals.len(), k, interval);
    }
}

/// [`restrict`] along axis `axis` of `axes` only (the others keep their whole interval):
/// callers that visit a grid of cells restrict one axis at a time and reuse the result.
///
/// # Panics
/// As [`restrict`], and if `axis >= axes`.
pub fn restrict_one(
    coefficients: &mut [f64],
    n: usize,
    axes: usize,
    axis: usize,
    (a, b): (f64, f64),
) {
    assert!(
        n <= MAX_BASIS && axis < axes && coefficients.len() == n.pow(axes as u32),
        "{} coefficients are not {n}^{axes}, or axis {axis} is not one of them",
        coefficients.len()
    );
    let mut fiber = [0.0; MAX_BASIS];
    let stride = n.pow((axes - 1 - axis) as u32);
    let block = stride * n;
    for start in (0..coefficients.len()).step_by(block) {
        for offset in 0..stride {
            let base = start + offset;
            for (i, f) in fiber[..n].iter_mut().enumerate() {
                *f = coefficients[base + i * stride];
            }
            restrict_axis(&mut fiber[..n], a, b);
            for (i, f) in fiber[..n].iter().enumerate() {
                coefficients[base + i * stride] = *f;
            }
        }
    }
}

/// The smallest coefficient of the restriction to every cell of a grid of `cells` per axis over
/// the unit box (`n` coefficients per axis, `axes` axes, the last fastest), cells in the same
/// order: a lower bound of the polynomial on each cell. Restricts one axis at a time and reuses
/// each restriction for the cells that share it (`cells + cells² + …` passes instead of `axes`
/// per cell).
///
/// # Panics
/// As [`restrict`].
pub fn cell_minima(coefficients: &[f64], n: usize, axes: usize, cells: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(cells.pow(axes as u32));
    // One working copy per depth: level `d` holds the restriction along the first `d` axes.
    let mut levels = vec![coefficients.to_vec(); axes + 1];
    descend(&mut levels, n, axes, cells, 0, &mut out);
    out
}

fn descend(
    levels: &mut [Vec<f64>],
    n: usize,
    axes: usize,
    cells: usize,
    axis: usize,
    out: &mut Vec<f64>,
) {
    if axis == axes {
        out.push(range(&levels[axes]).0);
        return;
    }
    for i in 0..cells {
        let (done, rest) = levels.split_at_mut(axis + 1);
        rest[0].copy_from_slice(&done[axis]);
        let cell = (i as f64 / cells as f64, (i + 1) as f64 / cells as f64);
        restrict_one(&mut rest[0], n, axes, axis, cell);
        descend(levels, n, axes, cells, axis + 1, out);
    }
}

/// The smallest and largest coefficient: bounds of the polynomial on its box.
pub fn range(coefficients: &[f64]) -> (f64, f64) {
    coefficients
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        })
}
