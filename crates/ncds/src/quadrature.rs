//! Quadrature rules on `[0, 1]` for the line integral of the Jacobian.

use std::num::NonZeroUsize;

/// Gauss–Legendre nodes and weights mapped to `[0, 1]` (weights sum to 1), ascending nodes.
/// Exact for polynomials of degree `2n − 1`.
pub fn gauss_legendre_unit(n: NonZeroUsize) -> (Vec<f64>, Vec<f64>) {
    let rule = gauss_quad::GaussLegendre::new(n);
    let mut pairs: Vec<(f64, f64)> = rule
        .as_node_weight_pairs()
        .iter()
        .map(|&(x, w)| (0.5 * (x + 1.0), 0.5 * w))
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    pairs.into_iter().unzip()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integrates_polynomials_up_to_degree_2n_minus_1_exactly() {
        for n in 1..=12 {
            let (t, w) = gauss_legendre_unit(NonZeroUsize::new(n).unwrap());
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-14);
            assert!(t.windows(2).all(|p| p[0] < p[1]) && t[0] > 0.0 && t[n - 1] < 1.0);
            for degree in 0..2 * n {
                let quad: f64 = t
                    .iter()
                    .zip(&w)
                    .map(|(t, w)| w * t.powi(degree as i32))
                    .sum();
                let exact = 1.0 / (degree as f64 + 1.0);
                assert!((quad - exact).abs() < 1e-13, "n={n} degree={degree}");
            }
        }
    }
}
