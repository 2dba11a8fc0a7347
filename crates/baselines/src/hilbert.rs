//! The Hilbert map (Ramos and Ott; the occupancy model of the original diffeomorphic transform,
//! docs/method.md §2): occupancy probability by logistic regression on Gaussian radial basis
//! features with fixed centres on a grid, fitted by iteratively reweighted least squares.

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use fields::{DistanceField, DistanceFieldHessian, Matrix, Vector};

/// What can go wrong fitting a Hilbert map.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HilbertError {
    /// Settings that cannot give a model.
    #[error("invalid Hilbert map settings: {0}")]
    InvalidConfig(String),
    /// Training samples that cannot give a model.
    #[error("invalid Hilbert map samples: {0}")]
    InvalidSamples(String),
    /// The Newton system was not positive definite (cannot happen with `λ > 0` and finite
    /// data; reported rather than hidden).
    #[error("the IRLS system at iteration {iteration} is not positive definite")]
    NotPositiveDefinite {
        /// 0-based iteration.
        iteration: usize,
    },
}

/// Settings of [`HilbertMap::fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct HilbertConfig<const D: usize> {
    /// Lower corner of the box the centres cover.
    pub lower: Vector<D>,
    /// Upper corner of that box.
    pub upper: Vector<D>,
    /// Centres per axis (a grid of `n^D` centres, the box's corners included).
    pub centres_per_axis: usize,
    /// RBF length scale as a multiple of the grid spacing (features `exp(−‖x − c‖²/(2ℓ²))`).
    pub length_scale_factor: f64,
    /// Ridge weight `λ` on the feature weights (the bias is not penalised).
    pub ridge: f64,
    /// At most this many Newton (IRLS) iterations.
    pub max_iterations: usize,
    /// Stop when the largest weight change is below this.
    pub tolerance: f64,
}

impl<const D: usize> HilbertConfig<D> {
    /// Defaults over a box: 20 centres per axis, ℓ = 1 spacing, λ = 1 (decision 0011), 50
    /// iterations, 1e-8.
    pub fn over(lower: Vector<D>, upper: Vector<D>) -> Self {
        Self {
            lower,
            upper,
            centres_per_axis: 20,
            length_scale_factor: 1.0,
            ridge: 1e0,
            max_iterations: 50,
            tolerance: 1e-8,
        }
    }

    fn validate(&self) -> Result<(), HilbertError> {
        let bad = |m: &str| Err(HilbertError::InvalidConfig(m.to_string()));
        if self.centres_per_axis < 2 {
            return bad("at least 2 centres per axis");
        }
        if self
            .centres_per_axis
            .checked_pow(D as u32)
            .is_none_or(|n| n > 20_000)
        {
            return bad("at most 20000 centres in all");
        }
        if !self
            .lower
            .iter()
            .zip(self.upper.iter())
            .all(|(l, u)| l.is_finite() && u.is_finite() && u > l)
        {
            return bad("the box needs finite corners with lower < upper on every axis");
        }
        if !(self.length_scale_factor > 0.0 && self.length_scale_factor.is_finite()) {
            return bad("the length scale factor must be positive and finite");
        }
        if !(self.ridge > 0.0 && self.ridge.is_finite()) {
            return bad("the ridge weight must be positive and finite");
        }
        if self.max_iterations == 0 || self.tolerance.is_nan() || self.tolerance <= 0.0 {
            return bad("iterations and tolerance must be positive");
        }
        Ok(())
    }
}

/// An occupancy map `p(x) = σ(w₀ + Σ_j w_j φ_j(x))`, `φ_j(x) = exp(−‖x − c_j‖²/(2ℓ²))`.
///
/// As a [`DistanceField`] it reports the *free-space margin* `Γ_HM = 1 − 2p` (negative where
/// the map says occupied, zero on the decision boundary `p = ½`, up to 1 in free space) with
/// its exact gradient `−2∇p` and Hessian `−2∇²p`. It is not a distance: its gradient is not a
/// unit vector and vanishes far from the data, which is what the original diffeomorphic
/// transform's generator builds on (see `docs/decisions/0011-hilbert-map.md`).
#[derive(Debug, Clone, PartialEq)]
pub struct HilbertMap<const D: usize> {
    centres: Vec<Vector<D>>,
    /// `1/(2ℓ²)`.
    inv_two_l2: f64,
    weights: Vec<f64>,
    bias: f64,
}

/// How [`HilbertMap::fit`] ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSummary {
    /// Newton iterations run.
    pub iterations: usize,
    /// Whether the weight change fell below the tolerance.
    pub converged: bool,
    /// Mean negative log-likelihood per sample at the end.
    pub mean_log_loss: f64,
}

impl<const D: usize> HilbertMap<D> {
    /// Fits the map to labelled samples (`occupied[i]` for `points[i]`) by IRLS: Newton steps
    /// on the ridge-penalised logistic log-likelihood, each solving `(ΦᵀSΦ + Λ) δ = −∇` by
    /// Cholesky (`S = diag(p(1 − p))`, `Λ = λ I` with the bias unpenalised).
    pub fn fit(
        points: &[Vector<D>],
        occupied: &[bool],
        config: &HilbertConfig<D>,
    ) -> Result<(Self, FitSummary), HilbertError> {
        config.validate()?;
        let bad = |m: String| Err(HilbertError::InvalidSamples(m));
        if points.len() != occupied.len() {
            return bad(format!(
                "{} points but {} labels",
                points.len(),
                occupied.len()
            ));
        }
        if points.iter().any(|p| p.iter().any(|v| !v.is_finite())) {
            return bad("a sample point is not finite".into());
        }
        let inside = occupied.iter().filter(|&&o| o).count();
        if inside == 0 || inside == occupied.len() {
            return bad("both occupied and free samples are needed".into());
        }
        let n = config.centres_per_axis;
        let spacing = (config.upper - config.lower) / (n - 1) as f64;
        let mut centres = Vec::with_capacity(n.pow(D as u32));
        for flat in 0..n.pow(D as u32) {
            let mut c = config.lower;
            let mut rest = flat;
            for axis in 0..D {
                c[axis] += spacing[axis] * (rest % n) as f64;
                rest /= n;
            }
            centres.push(c);
        }
        let l = config.length_scale_factor * spacing.max();
        let mut map = Self {
            centres,
            inv_two_l2: 1.0 / (2.0 * l * l),
            weights: vec![0.0; n.pow(D as u32)],
            bias: 0.0,
        };
        // Design matrix with a leading column of ones for the bias.
        let m = map.weights.len() + 1;
        let phi = Mat::<f64>::from_fn(points.len(), m, |i, j| {
            if j == 0 {
                1.0
            } else {
                map.feature(j - 1, &points[i])
            }
        });
        let y: Vec<f64> = occupied.iter().map(|&o| f64::from(u8::from(o))).collect();
        let mut w = Mat::<f64>::zeros(m, 1);
        let mut converged = false;
        let mut iterations = 0;
        for iteration in 0..config.max_iterations {
            iterations = iteration + 1;
            let logits = &phi * &w;
            let p: Vec<f64> = (0..points.len()).map(|i| sigmoid(logits[(i, 0)])).collect();
            // S Φ and the residual p − y.
            let s_phi = Mat::<f64>::from_fn(points.len(), m, |i, j| {
                (p[i] * (1.0 - p[i])).max(1e-12) * phi[(i, j)]
            });
            let resid = Mat::<f64>::from_fn(points.len(), 1, |i, _| p[i] - y[i]);
            let mut h = phi.transpose() * &s_phi;
            let mut g = phi.transpose() * &resid;
            for j in 1..m {
                h[(j, j)] += config.ridge;
                g[(j, 0)] += config.ridge * w[(j, 0)];
            }
            let chol = h
                .llt(Side::Lower)
                .map_err(|_| HilbertError::NotPositiveDefinite { iteration })?;
            let step = chol.solve(&g);
            let mut largest: f64 = 0.0;
            for j in 0..m {
                w[(j, 0)] -= step[(j, 0)];
                largest = largest.max(step[(j, 0)].abs());
            }
            if largest < config.tolerance {
                converged = true;
                break;
            }
        }
        map.bias = w[(0, 0)];
        for j in 1..m {
            map.weights[j - 1] = w[(j, 0)];
        }
        let mean_log_loss = points
            .iter()
            .zip(&y)
            .map(|(x, &t)| {
                let z = map.logit(x);
                // −[t log σ(z) + (1 − t) log(1 − σ(z))], written stably.
                softplus(z) - t * z
            })
            .sum::<f64>()
            / points.len() as f64;
        Ok((
            map,
            FitSummary {
                iterations,
                converged,
                mean_log_loss,
            },
        ))
    }

    fn feature(&self, j: usize, x: &Vector<D>) -> f64 {
        (-(x - self.centres[j]).norm_squared() * self.inv_two_l2).exp()
    }

    /// Number of RBF centres.
    pub fn centres(&self) -> usize {
        self.centres.len()
    }

    /// The arithmetic of one [`DistanceField`] query (value and gradient of `Γ_HM`, and with
    /// `hessian` its Hessian, [`DistanceFieldHessian`]), counted from the code by
    /// [`fields::FlopCount`]'s convention, the `nalgebra` expressions at their written cost (a
    /// `D`-vector's squared norm `2D − 1`, an outer product `D²`, a scaled or added `D × D`
    /// matrix `D²`, the identity's scaling included). Per centre: the offset, its squared norm
    /// and scaling, the weight and the sum (`3D + 2`), the gradient's term (`2D + 1`), and with
    /// the Hessian its term (`5D² + D + 1`); one `exp` each. Once: `2/(2ℓ²)`, the sigmoid (2
    /// and one `exp`) and the margin's chain rule (`D + 5`, with the Hessian `4D² + 3D + 6`).
    pub fn flops(&self, hessian: bool) -> fields::FlopCount {
        let (n, d) = (self.centres.len() as u64, D as u64);
        let (per_centre, once) = if hessian {
            (5 * d * d + 6 * d + 4, 1 + 2 + 4 * d * d + 3 * d + 6)
        } else {
            (5 * d + 3, 1 + 2 + d + 5)
        };
        fields::FlopCount {
            arithmetic: n * per_centre + once,
            library_calls: n + 1,
        }
    }

    /// Bytes of parameters one query reads: the centres, the weights and the bias.
    pub fn parameter_bytes(&self) -> usize {
        8 * (self.centres.len() * (D + 1) + 1)
    }

    /// The logit `w₀ + Σ_j w_j φ_j(x)`.
    pub fn logit(&self, x: &Vector<D>) -> f64 {
        self.bias
            + self
                .weights
                .iter()
                .enumerate()
                .map(|(j, w)| w * self.feature(j, x))
                .sum::<f64>()
    }

    /// Occupancy probability at `x`.
    pub fn occupancy(&self, x: &Vector<D>) -> f64 {
        sigmoid(self.logit(x))
    }

    /// The logit with its gradient.
    pub fn logit_and_gradient(&self, x: &Vector<D>) -> (f64, Vector<D>) {
        let (mut z, mut g) = (self.bias, Vector::<D>::zeros());
        let a = 2.0 * self.inv_two_l2;
        for (c, w) in self.centres.iter().zip(&self.weights) {
            let d = x - c;
            let wf = w * (-d.norm_squared() * self.inv_two_l2).exp();
            if wf == 0.0 {
                // A centre too far to matter (its feature underflowed): adding its zero terms
                // would change nothing, except 0 · ∞ = NaN at the edge of the f64 range.
                continue;
            }
            z += wf;
            g -= wf * a * d;
        }
        (z, g)
    }

    /// The logit with its gradient and Hessian.
    pub fn logit_jet(&self, x: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        let (mut z, mut g, mut h) = (self.bias, Vector::<D>::zeros(), Matrix::<D>::zeros());
        let a = 2.0 * self.inv_two_l2; // 1/ℓ²
        for (c, w) in self.centres.iter().zip(&self.weights) {
            let d = x - c;
            let wf = w * (-d.norm_squared() * self.inv_two_l2).exp();
            if wf == 0.0 {
                continue; // as in `logit_and_gradient`
            }
            z += wf;
            // ∇φ = −φ d/ℓ², ∇²φ = φ (d dᵀ/ℓ⁴ − I/ℓ²).
            g -= wf * a * d;
            h += wf * (a * a * d * d.transpose() - a * Matrix::<D>::identity());
        }
        (z, g, h)
    }

    /// Occupancy with its gradient and Hessian: `p = σ(z)`, `∇p = p(1−p)∇z`,
    /// `∇²p = p(1−p)[∇²z + (1 − 2p)∇z∇zᵀ]`.
    pub fn occupancy_jet(&self, x: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        let (z, gz, hz) = self.logit_jet(x);
        let p = sigmoid(z);
        let s = p * (1.0 - p);
        (p, s * gz, s * (hz + (1.0 - 2.0 * p) * gz * gz.transpose()))
    }
}

fn sigmoid(z: f64) -> f64 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

fn softplus(z: f64) -> f64 {
    z.max(0.0) + (-z.abs()).exp().ln_1p()
}

impl<const D: usize> DistanceField<D> for HilbertMap<D> {
    fn distance_and_gradient(&self, p: &Vector<D>) -> (f64, Vector<D>) {
        let (z, gz) = self.logit_and_gradient(p);
        let o = sigmoid(z);
        (1.0 - 2.0 * o, -2.0 * o * (1.0 - o) * gz)
    }
}

impl<const D: usize> DistanceFieldHessian<D> for HilbertMap<D> {
    fn distance_gradient_hessian(&self, p: &Vector<D>) -> (f64, Vector<D>, Matrix<D>) {
        let (o, g, h) = self.occupancy_jet(p);
        (1.0 - 2.0 * o, -2.0 * g, -2.0 * h)
    }
}

#[cfg(test)]
mod flop_tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn flops_match_a_count_of_the_code_by_hand() {
        // Three centres in 2-D: the count does not depend on the values.
        let map = HilbertMap::<2> {
            centres: vec![
                Vector2::new(0.0, 0.0),
                Vector2::new(1.0, 0.0),
                Vector2::new(0.0, 1.0),
            ],
            inv_two_l2: 2.0,
            weights: vec![1.0, -1.0, 0.5],
            bias: 0.1,
        };
        // Value and gradient. Per centre: x − c 2, |d|² 3, × 1/(2ℓ²) 1, × w 1, z += 1,
        // wf·a 1, ·d 2, g −= 2: 13. Once: a = 2·(1/(2ℓ²)) 1; sigmoid 1 + e, 1/(…) 2;
        // 1 − 2o 2; −2·o, 1 − o, their product 3, × ∇z 2: 10.
        let plain = map.flops(false);
        assert_eq!(plain.arithmetic, 3 * 13 + 10);
        assert_eq!(plain.library_calls, 3 + 1);
        // With the Hessian. Per centre: the value and gradient parts 8 + 5, then a·a 1, ·d 2,
        // ·dᵀ 4, a·I 4, the difference 4, × wf 4, h += 4: 36. Once: a 1; sigmoid 2;
        // s = p(1 − p) 2, s·∇z 2, 1 − 2p 2, ·∇z 2, ·∇zᵀ 4, ∇²z + … 4, s·(…) 4; 1 − 2o 2,
        // −2∇p 2, −2∇²p 4: 31.
        let jet = map.flops(true);
        assert_eq!(jet.arithmetic, 3 * 36 + 31);
        assert_eq!(jet.library_calls, 3 + 1);
        assert_eq!(map.parameter_bytes(), 8 * (3 * 3 + 1));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fields::testing::any_finite;
    use fields::{Circle, fd};
    use nalgebra::Vector2;
    use proptest::prelude::*;

    fn grid(per_axis: usize, offset: f64) -> Vec<Vector<2>> {
        let h = 2.0 / per_axis as f64;
        (0..per_axis * per_axis)
            .map(|k| {
                Vector2::new(
                    -1.0 + h * ((k % per_axis) as f64 + offset),
                    -1.0 + h * ((k / per_axis) as f64 + offset),
                )
            })
            .collect()
    }

    fn circle_map() -> (HilbertMap<2>, FitSummary, Circle) {
        let c = Circle::new(Vector2::new(0.1, -0.05), 0.5).unwrap();
        let pts = grid(60, 0.5);
        let occ: Vec<bool> = pts.iter().map(|p| c.distance(p) < 0.0).collect();
        let cfg = HilbertConfig::over(Vector2::new(-1.0, -1.0), Vector2::new(1.0, 1.0));
        let (m, s) = HilbertMap::fit(&pts, &occ, &cfg).unwrap();
        (m, s, c)
    }

    #[test]
    fn a_circle_is_classified_on_a_held_out_grid_and_the_fit_converges() {
        let (m, s, c) = circle_map();
        assert!(s.converged, "{s:?}");
        assert_eq!(m.centres(), 400);
        // Held out: a finer grid shifted off the training points.
        let test = grid(97, 0.31);
        let right = test
            .iter()
            .filter(|p| (m.occupancy(p) > 0.5) == (c.distance(p) < 0.0))
            .count();
        let accuracy = right as f64 / test.len() as f64;
        assert!(accuracy > 0.98, "{accuracy}");
        // Deep inside and far outside it is confident (the ridge keeps it short of certain:
        // 0.974 at the centre); Γ_HM has the right signs.
        assert!(m.occupancy(&Vector2::new(0.1, -0.05)) > 0.95);
        assert!(m.occupancy(&Vector2::new(-0.95, 0.95)) < 0.02);
        assert!(m.distance(&Vector2::new(0.1, -0.05)) < -0.9);
        assert!(m.distance(&Vector2::new(-0.95, 0.95)) > 0.96);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn gradients_and_hessians_match_finite_differences(
            x in -1.2..1.2f64, y in -1.2..1.2f64,
        ) {
            static MAP: std::sync::OnceLock<HilbertMap<2>> = std::sync::OnceLock::new();
            let m = MAP.get_or_init(|| circle_map().0);
            let p = Vector2::new(x, y);
            let (z, gz, hz) = m.logit_jet(&p);
            prop_assert!((z - m.logit(&p)).abs() < 1e-12);
            // The fitted logits are steep (tens per unit length): a small step keeps the
            // central differences' truncation error below the tolerance.
            let h = 1e-6;
            let fd_g = fd::gradient(|q| m.logit(q), &p, h);
            prop_assert!((gz - fd_g).norm() <= 1e-6 * (1.0 + gz.norm()), "{gz} vs {fd_g}");
            for axis in 0..2 {
                let fd_col = fd::gradient(|q| m.logit_and_gradient(q).1[axis], &p, h);
                let col = hz.row(axis).transpose();
                prop_assert!((col - fd_col).norm() <= 1e-5 * (1.0 + hz.norm()), "{hz} vs {fd_col}");
            }
            let (gamma, g, hess) = m.distance_gradient_hessian(&p);
            let (gamma2, g2) = m.distance_and_gradient(&p);
            prop_assert!((gamma - gamma2).abs() < 1e-15 && (g - g2).norm() < 1e-14);
            let fd_g = fd::gradient(|q| m.distance(q), &p, h);
            prop_assert!((g - fd_g).norm() <= 1e-6 * (1.0 + g.norm()), "{g} vs {fd_g}");
            for axis in 0..2 {
                let fd_col = fd::gradient(|q| m.distance_and_gradient(q).1[axis], &p, h);
                let col = hess.row(axis).transpose();
                prop_assert!(
                    (col - fd_col).norm() <= 1e-5 * (1.0 + hess.norm()),
                    "{hess} vs {fd_col}"
                );
            }
            prop_assert!((hess - hess.transpose()).norm() < 1e-12);
        }
    }

    #[test]
    fn bad_samples_and_settings_are_errors() {
        let cfg = HilbertConfig::over(Vector2::new(-1.0, -1.0), Vector2::new(1.0, 1.0));
        let pts = grid(10, 0.5);
        let half: Vec<bool> = pts.iter().map(|p| p.x < 0.0).collect();
        let all = vec![true; pts.len()];
        assert!(matches!(
            HilbertMap::fit(&pts, &all, &cfg),
            Err(HilbertError::InvalidSamples(_))
        ));
        assert!(matches!(
            HilbertMap::fit(&pts, &half[1..], &cfg),
            Err(HilbertError::InvalidSamples(_))
        ));
        let mut nan = pts.clone();
        nan[3].x = f64::NAN;
        assert!(matches!(
            HilbertMap::fit(&nan, &half, &cfg),
            Err(HilbertError::InvalidSamples(_))
        ));
        for broken in [
            HilbertConfig {
                centres_per_axis: 1,
                ..cfg.clone()
            },
            HilbertConfig {
                centres_per_axis: 200,
                ..cfg.clone()
            },
            HilbertConfig {
                ridge: 0.0,
                ..cfg.clone()
            },
            HilbertConfig {
                length_scale_factor: f64::INFINITY,
                ..cfg.clone()
            },
            HilbertConfig {
                upper: Vector2::new(-1.0, 1.0),
                ..cfg.clone()
            },
            HilbertConfig {
                max_iterations: 0,
                ..cfg.clone()
            },
        ] {
            assert!(matches!(
                HilbertMap::fit(&pts, &half, &broken),
                Err(HilbertError::InvalidConfig(_))
            ));
        }
    }

    #[test]
    fn far_from_the_data_the_margin_is_flat() {
        // The features decay: far away the occupancy is the bias's, the gradient vanishes
        // (no NaN, no push).
        let (m, _, _) = circle_map();
        let (gamma, g) = m.distance_and_gradient(&Vector2::new(40.0, -30.0));
        assert!(gamma.is_finite() && g.norm() == 0.0);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1500))]

        // A query is total: any finite point has a finite margin, gradient and Hessian.
        #[test]
        fn every_finite_point_has_a_finite_answer(x in any_finite(), y in any_finite()) {
            static MAP: std::sync::OnceLock<HilbertMap<2>> = std::sync::OnceLock::new();
            let m = MAP.get_or_init(|| circle_map().0);
            let p = Vector2::new(x, y);
            let (v, g, h) = m.distance_gradient_hessian(&p);
            prop_assert!(
                v.is_finite() && g.iter().all(|c| c.is_finite()) && h.iter().all(|c| c.is_finite()),
                "{p:?}: {v} {g:?} {h:?}"
            );
        }
    }
}
