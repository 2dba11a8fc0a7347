//! The tensor-product Bernstein field, its derivatives and the Euclidean extension.

use fields::simd::Isa;
use fields::{DistanceField, DistanceFieldHessian, Matrix, Vector};

use crate::basis::{AxisBasis, MAX_BASIS};
use crate::error::BpError;

/// A signed distance field `Γ(x) = Σ_I c_I Π_k B_{i_k}(u_k)` on a box mapped to `[0, 1]^D`,
/// extended outside the box by the Euclidean distance to it.
///
/// `n` Bernstein polynomials of degree `n − 1` per axis; the weights `c_I` are stored with the
/// last axis fastest (`I = i_0 n^{D−1} + … + i_{D−1}`). Outside the box the value is
/// `Γ(clamp(x)) + ‖x − clamp(x)‖`: continuous everywhere, with a gradient that jumps across the
/// box faces (decision 0006).
#[derive(Debug, Clone, PartialEq)]
pub struct BernsteinSdf<const D: usize> {
    n: usize,
    lower: Vector<D>,
    upper: Vector<D>,
    inv_size: Vector<D>,
    weights: Vec<f64>,
    /// The weights with the last two axes swapped and padded (`D ≥ 2`; empty for `D = 1`),
    /// for the value alone: there the last axis's sums of each block run side by side over
    /// contiguous weights (see `contract_value_body`).
    swapped: Vec<f64>,
}

/// [`BernsteinSdf::contract`]'s value alone (`D ≥ 2`, weights `swapped`), compiled for `isa`
/// (or the portable level where this CPU lacks it): the same bits on every level and as the
/// full contraction (tested).
fn contract_value_at<const D: usize>(
    isa: Isa,
    swapped: &[f64],
    n: usize,
    bases: &[[f64; MAX_BASIS]; D],
) -> f64 {
    fields::with_isa!(
        isa,
        contract_value_v4(swapped, n, bases),
        contract_value_v3(swapped, n, bases),
        contract_value_body(swapped, n, bases)
    )
}

/// [`contract_value_at`] compiled for [`Isa::X86V4`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]
fn contract_value_v4<const D: usize>(
    swapped: &[f64],
    n: usize,
    bases: &[[f64; MAX_BASIS]; D],
) -> f64 {
    contract_value_body(swapped, n, bases)
}

/// [`contract_value_at`] compiled for [`Isa::X86V3`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn contract_value_v3<const D: usize>(
    swapped: &[f64],
    n: usize,
    bases: &[[f64; MAX_BASIS]; D],
) -> f64 {
    contract_value_body(swapped, n, bases)
}

/// The contraction's loops: on every axis `v = Σ_i b_i · inner_i` from 0 in the order of
/// `i`, as [`BernsteinSdf::contract`] sums. Each block of the last two axes is read from the
/// swapped weights, so its `n` sums over the last axis advance side by side over contiguous
/// weights, each in its own order (vector lanes that reorder no sum); the second-to-last axis
/// then sums them. The axes before are summed as the blocks arrive, an odometer over their
/// indices: `acc[a]` holds axis `a`'s sum so far and passes it on, weighted, when its index
/// wraps, in the order the depth-first recursion would.
#[inline(always)]
fn contract_value_body<const D: usize>(
    swapped: &[f64],
    n: usize,
    bases: &[[f64; MAX_BASIS]; D],
) -> f64 {
    let (mid, last) = (&bases[D - 2], &bases[D - 1]);
    let p = padded(n);
    let mut acc = [0.0; D];
    let mut index = [0usize; D];
    let mut out = 0.0;
    for block in swapped.chunks_exact(n * p) {
        // Padded to whole vectors: the lanes past `n` sum zeros and are not read.
        let mut inner = [0.0; MAX_BASIS.div_ceil(LANES) * LANES];
        for (j, column) in block.chunks_exact(p).enumerate() {
            let c = last[j];
            for (lanes, ws) in inner
                .chunks_exact_mut(LANES)
                .zip(column.chunks_exact(LANES))
            {
                for (a, w) in lanes.iter_mut().zip(ws) {
                    *a += w * c;
                }
            }
        }
        let mut v = 0.0;
        for i in 0..n {
            v += mid[i] * inner[i];
        }
        // Up the prefix axes: add the block to the innermost sum, and each sum whose index
        // has run through all `n` to the one before it.
        let mut axis = D - 2;
        while axis > 0 {
            let a = axis - 1;
            acc[a] += bases[a][index[a]] * v;
            index[a] += 1;
            if index[a] < n {
                break;
            }
            v = acc[a];
            (acc[a], index[a]) = (0.0, 0);
            axis = a;
        }
        if axis == 0 {
            // The last block completes every axis.
            out = v;
        }
    }
    out
}

/// Lanes a column of the swapped weights is padded to: the width of an AVX-512 vector of
/// doubles (two of AVX2), so that a column's multiply-add is whole vectors.
const LANES: usize = 8;

/// The length of a padded column of `n` weights: `n` rounded up to [`LANES`].
fn padded(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// `weights` (last axis fastest) with the last two axes swapped and each column zero-padded
/// to [`padded`]`(n)`: within each block of `n²`, the entry at `(i, j)` moves to column `j`,
/// row `i`. Empty below two axes.
fn swap_last_axes(weights: &[f64], n: usize, axes: usize) -> Vec<f64> {
    if axes < 2 {
        return Vec::new();
    }
    let p = padded(n);
    let mut out = vec![0.0; weights.len() / n * p];
    for (block, into) in weights.chunks(n * n).zip(out.chunks_mut(n * p)) {
        for i in 0..n {
            for j in 0..n {
                into[j * p + i] = block[i * n + j];
            }
        }
    }
    out
}

/// Value, gradient and Hessian in unit-box coordinates, accumulated axis by axis.
#[derive(Clone, Copy)]
struct Jet<const D: usize> {
    value: f64,
    gradient: [f64; D],
    hessian: [[f64; D]; D],
}

impl<const D: usize> Jet<D> {
    const ZERO: Self = Self {
        value: 0.0,
        gradient: [0.0; D],
        hessian: [[0.0; D]; D],
    };
}

/// Validates a box and returns `1 / (upper − lower)`.
pub(crate) fn check_box<const D: usize>(
    lower: &Vector<D>,
    upper: &Vector<D>,
) -> Result<Vector<D>, BpError> {
    for axis in 0..D {
        let (lo, hi) = (lower[axis], upper[axis]);
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(BpError::InvalidBox { axis });
        }
    }
    Ok((upper - lower).map(|s| 1.0 / s))
}

/// Validates a basis size.
pub(crate) fn check_n(n: usize) -> Result<(), BpError> {
    if (2..=MAX_BASIS).contains(&n) {
        Ok(())
    } else {
        Err(BpError::BasisSize { n, max: MAX_BASIS })
    }
}

impl<const D: usize> BernsteinSdf<D> {
    /// A field from its basis size, box and `n^D` weights.
    pub fn new(
        n: usize,
        lower: Vector<D>,
        upper: Vector<D>,
        weights: Vec<f64>,
    ) -> Result<Self, BpError> {
        check_n(n)?;
        let inv_size = check_box(&lower, &upper)?;
        let expected = n.pow(D as u32);
        if weights.len() != expected || weights.iter().any(|w| !w.is_finite()) {
            return Err(BpError::Weights {
                expected,
                found: weights.len(),
            });
        }
        let swapped = swap_last_axes(&weights, n, D);
        Ok(Self {
            n,
            lower,
            upper,
            inv_size,
            weights,
            swapped,
        })
    }

    /// Basis functions per axis.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The arithmetic of one evaluation inside the box (value and gradient, and with
    /// `hessian` the Hessian), counted from its loops by [`fields::FlopCount`]'s convention,
    /// the norm's square root as one operation. Per axis, the basis at `u`: `u` itself (2),
    /// the de Casteljau elevations `Σ_{k<m} (3 + 3k)` with `m = n − 1`, the first derivatives
    /// (`2n`, if `m ≥ 1`) and the second ones (`4n`, if `m ≥ 2`; computed with or without
    /// `hessian`). The contraction: `n (4 + 2H)` on the last axis, and on an axis with `r`
    /// axes after it `n (inner + 4 + 2r + H (2 + 2r + r(r + 1)))`. Then the offset from the
    /// box and its norm (`3D`), the gradient's scaling (`D`) and the Hessian's (`D(D + 1)`).
    /// Outside the box the extension adds a few operations more.
    pub fn flops(&self, hessian: bool) -> fields::FlopCount {
        let (n, d, h) = (self.n as u64, D as u64, u64::from(hessian));
        let basis = self.basis_flops();
        let mut contract = n * (4 + 2 * h);
        for axis in (0..D.saturating_sub(1)).rev() {
            let r = (D - 1 - axis) as u64;
            contract = n * (contract + 4 + 2 * r + h * (2 + 2 * r + r * (r + 1)));
        }
        fields::FlopCount::arithmetic(d * basis + contract + 3 * d + d + h * d * (d + 1))
    }

    /// Arithmetic of one axis's basis at a point, as [`Self::flops`] counts it.
    fn basis_flops(&self) -> u64 {
        let n = self.n as u64;
        let m = n - 1;
        let mut basis = 2 + 3 * m + 3 * m * m.saturating_sub(1) / 2;
        if m >= 1 {
            basis += 2 * n;
        }
        if m >= 2 {
            basis += 4 * n;
        }
        basis
    }

    /// Arithmetic of one value without the gradient ([`DistanceField::distance`]), counted as
    /// [`Self::flops`] counts: the same bases per axis, the contraction of values alone (`2n`
    /// on the last axis, `n (inner + 2)` on each other), and the offset from the box and its
    /// norm (`3D`).
    pub fn flops_value(&self) -> fields::FlopCount {
        let (n, d) = (self.n as u64, D as u64);
        let basis = self.basis_flops();
        let mut contract = 2 * n;
        for _ in 0..D.saturating_sub(1) {
            contract = n * (contract + 2);
        }
        fields::FlopCount::arithmetic(d * basis + contract + 3 * d)
    }

    /// Bounds of the polynomial on the sub-box `[lo, hi]` of its box (physical coordinates,
    /// clamped to the box): the smallest and largest Bernstein coefficient of its restriction
    /// there (`crate::subdivide`). Rigorous up to rounding (every coefficient is a convex
    /// combination of the weights); tight as the sub-box shrinks: on a point both equal the
    /// polynomial's value there.
    pub fn range_on(&self, lo: &Vector<D>, hi: &Vector<D>) -> (f64, f64) {
        let unit = |x: f64, k: usize| ((x - self.lower[k]) * self.inv_size[k]).clamp(0.0, 1.0);
        let intervals: [(f64, f64); D] = std::array::from_fn(|k| {
            let (a, b) = (unit(lo[k], k), unit(hi[k], k));
            (a.min(b), a.max(b))
        });
        let mut c = self.weights.clone();
        crate::subdivide::restrict(&mut c, self.n, &intervals);
        crate::subdivide::range(&c)
    }

    /// Lower corner of the box.
    pub fn lower(&self) -> Vector<D> {
        self.lower
    }

    /// Upper corner of the box.
    pub fn upper(&self) -> Vector<D> {
        self.upper
    }

    /// The weights, last axis fastest.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Whether `x` lies in the closed box (where the polynomial itself is evaluated).
    pub fn contains(&self, x: &Vector<D>) -> bool {
        (0..D).all(|k| x[k] >= self.lower[k] && x[k] <= self.upper[k])
    }

    fn bases(&self, c: &Vector<D>) -> [AxisBasis; D] {
        std::array::from_fn(|k| AxisBasis::new(self.n, (c[k] - self.lower[k]) * self.inv_size[k]))
    }

    /// `x` clamped to the box, and its offset from there (zero inside).
    #[inline]
    fn split(&self, x: &Vector<D>) -> (Vector<D>, Vector<D>) {
        let mut clamped = *x;
        for k in 0..D {
            clamped[k] = x[k].clamp(self.lower[k], self.upper[k]);
        }
        (clamped, x - clamped)
    }

    /// The value alone in physical coordinates, with the extension: the same number as
    /// [`Self::evaluate`]'s (the same sums in the same order), without the derivatives' sums.
    #[inline]
    fn value(&self, x: &Vector<D>) -> f64 {
        self.distance_at(Isa::current(), x)
    }

    /// [`DistanceField::distance`] with its contraction compiled for `isa` (or the portable
    /// level where this CPU lacks it): the same bits on every level (tested), for tests and
    /// comparisons of the levels.
    #[inline]
    pub fn distance_at(&self, isa: Isa, x: &Vector<D>) -> f64 {
        let (clamped, outside) = self.split(x);
        let bases: [[f64; MAX_BASIS]; D] = std::array::from_fn(|k| {
            AxisBasis::values(self.n, (clamped[k] - self.lower[k]) * self.inv_size[k])
        });
        let value = if D == 1 {
            let mut v = 0.0;
            for (w, b) in self.weights.iter().zip(&bases[0]) {
                v += w * b;
            }
            v
        } else {
            contract_value_at(isa, &self.swapped, self.n, &bases)
        };
        let mut r = outside.norm();
        if r == 0.0 {
            return value;
        }
        if !r.is_finite() {
            // As in `evaluate`: the length of a huge offset, scaled first.
            let m = outside.amax();
            r = (m * (outside / m).norm()).min(f64::MAX);
        }
        (value + r).min(f64::MAX)
    }

    /// Depth-first contraction of the weight block at `offset` (axes `axis..D`).
    fn contract<const H: bool>(
        &self,
        bases: &[AxisBasis; D],
        axis: usize,
        offset: usize,
    ) -> Jet<D> {
        let n = self.n;
        let b = &bases[axis];
        let mut jet = Jet::ZERO;
        if axis + 1 == D {
            let row = &self.weights[offset..offset + n];
            let (mut v, mut g, mut h) = (0.0, 0.0, 0.0);
            for (i, w) in row.iter().enumerate() {
                v += w * b.value[i];
                g += w * b.first[i];
                if H {
                    h += w * b.second[i];
                }
            }
            jet.value = v;
            jet.gradient[axis] = g;
            jet.hessian[axis][axis] = h;
            return jet;
        }
        let stride = n.pow((D - 1 - axis) as u32);
        for i in 0..n {
            let inner = self.contract::<H>(bases, axis + 1, offset + i * stride);
            let (bv, bd) = (b.value[i], b.first[i]);
            jet.value += bv * inner.value;
            jet.gradient[axis] += bd * inner.value;
            for k in axis + 1..D {
                jet.gradient[k] += bv * inner.gradient[k];
            }
            if H {
                jet.hessian[axis][axis] += b.second[i] * inner.value;
                for k in axis + 1..D {
                    jet.hessian[axis][k] += bd * inner.gradient[k];
                    for l in k..D {
                        jet.hessian[k][l] += bv * inner.hessian[k][l];
                    }
                }
            }
        }
        jet
    }

    /// Value, gradient and (if `H`) Hessian in physical coordinates, with the extension.
    #[inline]
    fn evaluate<const H: bool>(&self, x: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        let (clamped, outside) = self.split(x);
        let jet = self.contract::<H>(&self.bases(&clamped), 0, 0);
        let mut gradient = Vector::<D>::zeros();
        let mut hessian = Matrix::<D>::zeros();
        for k in 0..D {
            gradient[k] = jet.gradient[k] * self.inv_size[k];
            if H {
                for l in k..D {
                    let h = jet.hessian[k][l] * self.inv_size[k] * self.inv_size[l];
                    hessian[(k, l)] = h;
                    hessian[(l, k)] = h;
                }
            }
        }
        let mut r = outside.norm();
        if r == 0.0 {
            return (jet.value, gradient, hessian);
        }
        // Outside: Γ(x) = P(c(x)) + ‖x − c(x)‖ with c the projection onto the box; P's
        // derivatives survive along the axes that are not clamped.
        let mut normal = outside / r;
        if !r.is_finite() {
            // Beyond about 1e154 the squares overflow: the same length, scaled first. It
            // saturates at f64::MAX only for points within a factor √D of f64::MAX itself.
            let m = outside.amax();
            let unit = outside / m;
            let length = unit.norm();
            normal = unit / length;
            r = (m * length).min(f64::MAX);
        }
        for k in 0..D {
            if outside[k] != 0.0 {
                gradient[k] = normal[k];
            }
        }
        if H {
            for k in 0..D {
                for l in 0..D {
                    let (ck, cl) = (outside[k] != 0.0, outside[l] != 0.0);
                    hessian[(k, l)] = match (ck, cl) {
                        (false, false) => hessian[(k, l)],
                        (true, true) => {
                            (if k == l { 1.0 } else { 0.0 } - normal[k] * normal[l]) / r
                        }
                        _ => 0.0,
                    };
                }
            }
        }
        ((jet.value + r).min(f64::MAX), gradient, hessian)
    }
}

impl<const D: usize> DistanceField<D> for BernsteinSdf<D> {
    #[inline]
    fn distance_and_gradient(&self, p: &Vector<D>) -> (f64, Vector<D>) {
        let (v, g, _) = self.evaluate::<false>(p);
        (v, g)
    }

    /// The value without the gradient's sums: the same number, in about half the work.
    #[inline]
    fn distance(&self, p: &Vector<D>) -> f64 {
        self.value(p)
    }
}

impl<const D: usize> DistanceFieldHessian<D> for BernsteinSdf<D> {
    #[inline]
    fn distance_gradient_hessian(&self, p: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        self.evaluate::<true>(p)
    }
}

/// The design-matrix row of `x` (which must lie in the box): the `n^D` basis products, and for
/// each axis `k` with `derivative == Some(k)` their derivative with respect to `x_k`.
pub(crate) fn basis_row<const D: usize>(
    n: usize,
    lower: &Vector<D>,
    inv_size: &Vector<D>,
    x: &Vector<D>,
    derivative: Option<usize>,
    out: &mut [f64],
) {
    let bases: [AxisBasis; D] =
        std::array::from_fn(|k| AxisBasis::new(n, (x[k] - lower[k]) * inv_size[k]));
    let mut index = [0usize; D];
    for o in out.iter_mut() {
        let mut p = 1.0;
        for k in 0..D {
            p *= if derivative == Some(k) {
                bases[k].first[index[k]] * inv_size[k]
            } else {
                bases[k].value[index[k]]
            };
        }
        *o = p;
        // Advance the multi-index, last axis fastest.
        for k in (0..D).rev() {
            index[k] += 1;
            if index[k] < n {
                break;
            }
            index[k] = 0;
        }
    }
}
