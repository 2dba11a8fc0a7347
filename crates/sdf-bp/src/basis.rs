//! The Bernstein basis of one axis with its first two derivatives, on the unit interval.

/// The largest number of basis functions per axis this crate supports.
///
/// Per-axis work arrays live on the stack, so the limit is a compile-time constant; 24 is well
/// above the paper's largest setting (14 per robot link).
pub const MAX_BASIS: usize = 24;

/// Values, first and second derivatives of the `n` Bernstein polynomials of degree `n − 1` at
/// one coordinate `u ∈ [0, 1]`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AxisBasis {
    pub(crate) value: [f64; MAX_BASIS],
    pub(crate) first: [f64; MAX_BASIS],
    pub(crate) second: [f64; MAX_BASIS],
}

/// Raises the Bernstein values of degree `k` (in `b[..=k]`) to degree `k + 1`, in place.
#[inline]
fn elevate(b: &mut [f64; MAX_BASIS], k: usize, u: f64) {
    let v = 1.0 - u;
    b[k + 1] = u * b[k];
    for j in (1..=k).rev() {
        b[j] = v * b[j] + u * b[j - 1];
    }
    b[0] *= v;
}

impl AxisBasis {
    /// The values alone of [`AxisBasis::new`] (the same numbers: the same elevations, without
    /// the derivatives taken on the way).
    #[inline]
    pub(crate) fn values(n: usize, u: f64) -> [f64; MAX_BASIS] {
        debug_assert!((1..=MAX_BASIS).contains(&n));
        let mut b = [0.0; MAX_BASIS];
        b[0] = 1.0;
        for k in 0..n - 1 {
            elevate(&mut b, k, u);
        }
        b
    }

    /// The basis of `n` functions (degree `n − 1`) at `u`; `1 ≤ n ≤ MAX_BASIS`.
    ///
    /// Uses the de Casteljau recurrence (stable, no binomial coefficients) and the identities
    /// `B'ᵐᵢ = m (Bᵐ⁻¹ᵢ₋₁ − Bᵐ⁻¹ᵢ)` and
    /// `B''ᵐᵢ = m (m − 1) (Bᵐ⁻²ᵢ₋₂ − 2 Bᵐ⁻²ᵢ₋₁ + Bᵐ⁻²ᵢ)`.
    #[inline]
    pub(crate) fn new(n: usize, u: f64) -> Self {
        debug_assert!((1..=MAX_BASIS).contains(&n));
        let m = n - 1;
        let mut b = [0.0; MAX_BASIS];
        b[0] = 1.0;
        let mut out = Self {
            value: [0.0; MAX_BASIS],
            first: [0.0; MAX_BASIS],
            second: [0.0; MAX_BASIS],
        };
        // Degree m − 2 (if it exists): second derivatives.
        let mut k = 0;
        if m >= 2 {
            while k < m - 2 {
                elevate(&mut b, k, u);
                k += 1;
            }
            let c = (m * (m - 1)) as f64;
            for i in 0..n {
                let at = |j: isize| -> f64 {
                    if j < 0 || j as usize > m - 2 {
                        0.0
                    } else {
                        b[j as usize]
                    }
                };
                let i = i as isize;
                out.second[i as usize] = c * (at(i - 2) - 2.0 * at(i - 1) + at(i));
            }
        }
        // Degree m − 1 (if it exists): first derivatives.
        if m >= 1 {
            while k < m - 1 {
                elevate(&mut b, k, u);
                k += 1;
            }
            let c = m as f64;
            for i in 0..n {
                let left = if i >= 1 { b[i - 1] } else { 0.0 };
                let right = if i < m { b[i] } else { 0.0 };
                out.first[i] = c * (left - right);
            }
        }
        while k < m {
            elevate(&mut b, k, u);
            k += 1;
        }
        out.value[..n].copy_from_slice(&b[..n]);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn binomial(n: usize, k: usize) -> f64 {
        (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
    }

    fn direct(n: usize, i: usize, u: f64) -> f64 {
        let m = n - 1;
        binomial(m, i) * u.powi(i as i32) * (1.0 - u).powi((m - i) as i32)
    }

    #[test]
    fn values_match_the_closed_form_and_sum_to_one() {
        for n in [1, 2, 3, 8, 14, MAX_BASIS] {
            for &u in &[0.0, 0.13, 0.5, 0.77, 1.0] {
                let b = AxisBasis::new(n, u);
                let sum: f64 = b.value[..n].iter().sum();
                assert!((sum - 1.0).abs() < 1e-13, "n {n} u {u}: {sum}");
                for i in 0..n {
                    assert!((b.value[i] - direct(n, i, u)).abs() < 1e-13);
                }
                // Derivatives of a partition of unity sum to zero.
                assert!(b.first[..n].iter().sum::<f64>().abs() < 1e-9);
                assert!(b.second[..n].iter().sum::<f64>().abs() < 1e-7);
            }
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let h = 1e-6;
        for n in [2, 3, 5, 8, 16] {
            for &u in &[0.05, 0.3, 0.61, 0.95] {
                let b = AxisBasis::new(n, u);
                for i in 0..n {
                    let d1 = (direct(n, i, u + h) - direct(n, i, u - h)) / (2.0 * h);
                    let h2 = 1e-4;
                    let d2 = (direct(n, i, u + h2) - 2.0 * direct(n, i, u) + direct(n, i, u - h2))
                        / (h2 * h2);
                    let s = 1.0 + binomial(n - 1, i) * (n * n) as f64;
                    assert!((b.first[i] - d1).abs() < 1e-7 * s, "n {n} i {i} u {u}");
                    assert!((b.second[i] - d2).abs() < 1e-5 * s, "n {n} i {i} u {u}");
                }
            }
        }
    }
}
