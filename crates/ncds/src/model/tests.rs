//! The inference path against candle's forward pass and autodiff, its Jacobian against finite
//! differences, and the model invariants.

use fields::testing::any_finite;
use proptest::prelude::{ProptestConfig, prop_assert, proptest};

use super::*;
use crate::train::reference_forward;

fn norm2() -> Normalisation {
    Normalisation {
        goal: vec![1.0, -2.0],
        scale: 40.0,
        time_scale: 0.005,
    }
}

/// A network with weights large enough that `G` matters (the initial output layer is scaled
/// down): the output layer is multiplied by 10 and the biases are randomised.
fn weights(dim: usize, hidden: &[usize], nodes: usize, seed: u64) -> NcdsWeights {
    let norm = Normalisation {
        goal: vec![0.5; dim],
        scale: 3.0,
        time_scale: 0.01,
    };
    let mut w = NcdsWeights::initial(dim, hidden, nodes, 1e-3, norm, seed).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 1);
    let last = w.layers.len() - 1;
    for (l, layer) in w.layers.iter_mut().enumerate() {
        if l == last {
            layer.weight.iter_mut().for_each(|v| *v *= 10.0);
        }
        layer
            .bias
            .iter_mut()
            .for_each(|b| *b = rng.random_range(-0.5..0.5));
    }
    w.eps_raw = (0..dim).map(|i| -1.0 + 0.3 * i as f64).collect();
    w
}

fn random_points(dim: usize, n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..dim * n).map(|_| rng.random_range(-1.5..1.5)).collect()
}

#[test]
fn inference_matches_candle_forward_pass_in_f64() {
    for (dim, hidden, nodes) in [
        (2, vec![100, 100], 8),
        (3, vec![20, 30, 10], 5),
        (7, vec![64, 64], 4),
    ] {
        let w = weights(dim, &hidden, nodes, 11);
        let pts = random_points(dim, 50, 3);
        let (f_ref, _) = reference_forward(&w, &pts, &vec![0.0; pts.len()]).unwrap();
        let max_diff = match dim {
            2 => max_diff_for::<2>(&w, &pts, &f_ref),
            3 => max_diff_for::<3>(&w, &pts, &f_ref),
            7 => max_diff_for::<7>(&w, &pts, &f_ref),
            _ => unreachable!(),
        };
        assert!(max_diff <= 1e-10, "D = {dim}: max |Δf| = {max_diff}");
    }
}

fn max_diff_for<const D: usize>(w: &NcdsWeights, pts: &[f64], f_ref: &[f64]) -> f64 {
    let m = Ncds::<D>::new(w).unwrap();
    pts.chunks(D)
        .zip(f_ref.chunks(D))
        .map(|(p, r)| {
            (m.velocity_normalised(&Vector::<D>::from_column_slice(p))
                - Vector::<D>::from_column_slice(r))
            .amax()
        })
        .fold(0.0, f64::max)
}

/// The one-pass velocity and Jacobian against candle's autodiff, finite differences and the
/// velocity-only path, at random points.
fn check_jacobian<const D: usize>(w: &NcdsWeights, seed: u64) {
    let m = Ncds::<D>::new(w).unwrap();
    let pts = random_points(D, 20, seed);
    for p in pts.chunks(D) {
        let q = Vector::<D>::from_column_slice(p);
        let (v, j) = m.velocity_and_jacobian_normalised(&q);
        // The physical-unit wrapper against the separate velocity and Jacobian.
        let x = m.denormalise(&q);
        let (v_phys, j_phys) = VectorField::velocity_and_jacobian(&m, &x).unwrap();
        let v_sep = m.velocity(&x).unwrap();
        assert!((v_phys - v_sep).amax() <= 1e-13 * (1.0 + v_sep.amax()));
        assert_eq!(j_phys, m.jacobian(&x).unwrap());
        let v_ref = m.velocity_normalised(&q);
        assert!(
            (v - v_ref).amax() <= 1e-13 * (1.0 + v_ref.amax()),
            "{v} vs {v_ref}"
        );
        for i in 0..D {
            // Row i of the Jacobian is the input gradient of f_i.
            let mut ct = vec![0.0; D];
            ct[i] = 1.0;
            let (_, grad) = reference_forward(w, p, &ct).unwrap();
            for c in 0..D {
                assert!(
                    (j[(i, c)] - grad[c]).abs() < 1e-10,
                    "row {i} col {c}: {} vs {}",
                    j[(i, c)],
                    grad[c]
                );
            }
        }
        let fd = fields::fd::jacobian(|x| m.velocity_normalised(x), &q, 1e-6);
        assert!((fd - j).amax() < 1e-6 * (1.0 + j.amax()));
    }
}

#[test]
fn jacobian_matches_candle_autodiff_and_finite_differences() {
    // One block of nodes with padded lanes.
    check_jacobian::<3>(&weights(3, &[40, 40], 6, 5), 8);
    // Two blocks (12 nodes), three hidden layers of unequal widths (row remainders).
    check_jacobian::<2>(&weights(2, &[16, 22, 9], 12, 6), 9);
}

#[test]
fn physical_units_and_goal() {
    let mut w = weights(2, &[16, 16], 8, 2);
    w.normalisation = norm2();
    let m = Ncds::<2>::new(&w).unwrap();
    let goal = Vector::<2>::new(1.0, -2.0);
    assert_eq!(m.attractor(), goal);
    assert_eq!(m.velocity(&goal).unwrap(), Vector::<2>::zeros());
    let x = Vector::<2>::new(11.0, 3.0);
    let q = (x - goal) / 40.0;
    let expected = m.velocity_normalised(&q) * (40.0 / 0.005);
    assert!((m.velocity(&x).unwrap() - expected).norm() < 1e-9 * expected.norm());
    let j = VectorField::jacobian(&m, &x).unwrap();
    let fd = fields::fd::jacobian_result(|y| m.velocity(y), &x, 1e-4).unwrap();
    assert!((j - fd).amax() < 1e-5 * j.amax());
    assert!((m.claimed_rate().unwrap() - m.eps().min() / 0.005).abs() < 1e-12);
    assert_eq!(
        m.velocity(&Vector::<2>::new(f64::NAN, 0.0)),
        Err(FieldError::NonFiniteInput)
    );
}

#[test]
fn more_quadrature_nodes_converge_to_the_line_integral() {
    let base = weights(2, &[32, 32], 4, 9);
    let q = Vector::<2>::new(0.8, -0.6);
    let f = |n: usize| {
        let mut w = base.clone();
        w.quadrature_nodes = n;
        Ncds::<2>::new(&w).unwrap().velocity_normalised(&q)
    };
    let (f2, f4, f16) = (f(2), f(4), f(16));
    assert!((f4 - f16).norm() < (f2 - f16).norm());
    assert!((f(12) - f16).norm() < 1e-9 * f16.norm());
}

#[test]
fn invalid_weights_are_rejected_with_a_reason() {
    let good = weights(2, &[8, 8], 4, 1);
    let check = |f: &dyn Fn(&mut NcdsWeights), needle: &str| {
        let mut w = good.clone();
        f(&mut w);
        let e = Ncds::<2>::new(&w).unwrap_err().to_string();
        assert!(e.contains(needle), "{e} does not mention {needle}");
    };
    check(
        &|w| w.layers[1].weight.pop().map(|_| ()).unwrap_or(()),
        "wrong number",
    );
    check(&|w| w.layers[0].weight[0] = f64::NAN, "non-finite");
    check(&|w| w.layers.truncate(1), "hidden layer");
    check(&|w| w.eps_floor = 0.0, "eps_floor");
    check(&|w| w.quadrature_nodes = 0, "quadrature");
    check(&|w| w.quadrature_nodes = MAX_NODES + 1, "quadrature");
    check(&|w| w.normalisation.scale = -1.0, "scale");
    check(&|w| w.eps_raw.push(0.0), "eps_raw");
    assert!(
        Ncds::<3>::new(&good)
            .unwrap_err()
            .to_string()
            .contains("D = 2")
    );
    let wide = NcdsWeights::initial(2, &[MAX_WIDTH + 1], 4, 1e-3, norm2(), 0);
    assert!(wide.is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// The model Jacobian is negative definite with margin min ε, at any point.
    #[test]
    fn model_jacobian_is_negative_definite(x in -3.0..3.0f64, y in -3.0..3.0f64) {
        let w = weights(2, &[32, 32], 8, 4);
        let m = Ncds::<2>::new(&w).unwrap();
        let g = m.jacobian_network(&Vector::<2>::new(x, y));
        let jhat = -(g.transpose() * g + Matrix::<2>::from_diagonal(m.eps()));
        let sym = (jhat + jhat.transpose()) * 0.5;
        prop_assert!(sym.symmetric_eigenvalues().max() <= -m.eps().min() + 1e-12);
    }

    #[test]
    fn softplus_is_positive_and_accurate(x in -50.0..50.0f64) {
        let s = softplus(x);
        prop_assert!(s > 0.0 || x < -40.0);
        prop_assert!((s - (1.0 + x.exp()).ln()).abs() < 1e-12 * (1.0 + s));
    }
}

#[test]
fn operation_counts_of_the_default_network_by_hand() {
    let m = Ncds::<2>::new(&weights(2, &[100, 100], 8, 1)).unwrap();
    // One block of 8 nodes. First layer: 100 rows × (W₀q: 4 + 8 lanes × (2 + tanh 36)) =
    // 30 800; hidden 100×100: 2·10⁴·8 = 160 000 + tanh 100·8·36 = 28 800; output 4×100:
    // 6 400. Per node 8 + 8 + 4, eight nodes: 160. End: 4.
    assert_eq!(
        m.flops_velocity().arithmetic,
        30_800 + 188_800 + 6_400 + 160 + 4
    );
    // With the Jacobian: first layer 100 × (4 + 8 × 43) = 34 800; hidden: 3 streams ×
    // 160 000 + tanh 28 800 + tangent factors 2·100·8·3 = 4 800; output 3 × 6 400. Per node
    // 8 + 12 + 16 + 2 × 32 = 100. End: 4 + 4.
    assert_eq!(
        m.flops_velocity_and_jacobian().arithmetic,
        34_800 + 513_600 + 19_200 + 800 + 8
    );
    // Nine nodes take two blocks: the padding lanes are computed, the tail only for the nine.
    let m9 = Ncds::<2>::new(&weights(2, &[100, 100], 9, 1)).unwrap();
    assert_eq!(
        m9.flops_velocity().arithmetic,
        2 * (30_800 + 188_800 + 6_400) + 9 * 20 + 4
    );
}

/// Every instruction-set level gives the same bits, for the velocity and the one-pass
/// Jacobian, on networks whose widths are and are not multiples of the vector width.
#[test]
fn every_instruction_set_gives_the_same_bits() {
    fn check<const D: usize>(hidden: &[usize], nodes: usize) {
        let m = Ncds::<D>::new(&weights(D, hidden, nodes, 5)).unwrap();
        for p in random_points(D, 30, 9).chunks(D) {
            let q = Vector::<D>::from_column_slice(p);
            let portable = m.velocity_normalised_at(Isa::Portable, &q);
            let portable_j = m.velocity_and_jacobian_normalised_at(Isa::Portable, &q);
            for isa in Isa::ALL {
                let v = m.velocity_normalised_at(isa, &q);
                let vj = m.velocity_and_jacobian_normalised_at(isa, &q);
                let bits = |v: &Vector<D>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&v), bits(&portable), "{} velocity", isa.name());
                assert_eq!(bits(&vj.0), bits(&portable_j.0), "{}", isa.name());
                let jb = |m: &Matrix<D>| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(jb(&vj.1), jb(&portable_j.1), "{} Jacobian", isa.name());
            }
            assert_eq!(m.velocity_normalised(&q), portable);
        }
    }
    check::<2>(&[100, 100], 8);
    check::<3>(&[21, 13, 7], 11);
    check::<7>(&[64, 64], 4);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1500))]

    // A query is total: at any finite state the model answers with a finite velocity and
    // Jacobian, or with a typed error, never a NaN or an infinity.
    #[test]
    fn every_finite_state_has_a_finite_answer_or_an_error(x in any_finite(), y in any_finite()) {
        let m = Ncds::<2>::new(&weights(2, &[12, 12], 5, 9)).unwrap();
        let p = Vector::<2>::new(x, y);
        match m.velocity_and_jacobian(&p) {
            Ok((v, j)) => prop_assert!(
                v.iter().chain(j.iter()).all(|c| c.is_finite()),
                "{p:?}: {v:?} {j:?}"
            ),
            // Refusing is for states far outside the data, never for ordinary ones.
            Err(e) => prop_assert!(p.amax() > 1e3, "{p:?}: {e}"),
        }
        if let Ok(v) = m.velocity(&p) {
            prop_assert!(v.iter().all(|c| c.is_finite()), "{p:?}: {v:?}");
        }
    }
}
