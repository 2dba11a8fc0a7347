use fields::simd::Isa;
use fields::testing::any_finite;
use fields::{Circle, DistanceField, DistanceFieldHessian, Vector, fd};
use nalgebra::{Vector2, Vector3};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

use crate::{Activation, MlpError, MlpSdf, MlpWeights, TrainConfig, reference_jets, train};

const SMOOTH: Activation = Activation::Softplus { beta: 3.0 };

fn net<const D: usize>(activation: Activation, seed: u64) -> MlpSdf<D> {
    let offset = (0..D).map(|k| 0.1 * k as f64).collect();
    MlpSdf::new(MlpWeights::initial(D, &[24, 16, 8], activation, offset, 0.8, seed).unwrap())
        .unwrap()
}

fn agree<const D: usize>(activation: Activation) {
    let field = net::<D>(activation, 5);
    let points: Vec<Vector<D>> = (0..50)
        .map(|i| Vector::<D>::from_fn(|k, _| ((i * (k + 3)) as f64 * 0.7311).sin() * 1.5))
        .collect();
    let reference = reference_jets(field.weights(), &points).unwrap();
    for (p, (v, g, h)) in points.iter().zip(&reference) {
        let (fv, fg, fh) = field.distance_gradient_hessian(p);
        assert!((fv - v).abs() <= 1e-10, "value at {p:?}");
        for k in 0..D {
            assert!((fg[k] - g[k]).abs() <= 1e-10, "gradient at {p:?}");
        }
        if matches!(activation, Activation::Softplus { .. }) {
            let mut idx = 0;
            for k in 0..D {
                for l in k..D {
                    assert!((fh[(k, l)] - h[idx]).abs() <= 1e-10, "Hessian at {p:?}");
                    idx += 1;
                }
            }
        } else {
            assert!(h.iter().all(|x| x.abs() <= 1e-10) && fh.norm() == 0.0);
        }
    }
}

#[test]
fn fast_path_agrees_with_the_training_graph() {
    agree::<2>(SMOOTH);
    agree::<3>(SMOOTH);
    agree::<2>(Activation::Relu);
    agree::<3>(Activation::Relu);
}

/// Every instruction-set level gives the same bits (value, gradient, Hessian), in every
/// stream count the fast path has (D = 1, 2, 3, with and without the Hessian).
#[test]
fn every_instruction_set_gives_the_same_bits() {
    fn check<const D: usize>(activation: Activation) {
        let field = net::<D>(activation, 7);
        for i in 0..40 {
            let p = Vector::<D>::from_fn(|k, _| ((i * (k + 2)) as f64 * 0.413).cos() * 1.3);
            let bits = |(v, g, h): (f64, Vector<D>, nalgebra::SMatrix<f64, D, D>)| {
                let mut b = vec![v.to_bits()];
                b.extend(g.iter().chain(h.iter()).map(|x| x.to_bits()));
                b
            };
            let portable = bits(field.evaluate_at::<true>(Isa::Portable, &p));
            let portable_g = bits(field.evaluate_at::<false>(Isa::Portable, &p));
            for isa in Isa::ALL {
                assert_eq!(
                    bits(field.evaluate_at::<true>(isa, &p)),
                    portable,
                    "{}",
                    isa.name()
                );
                assert_eq!(bits(field.evaluate_at::<false>(isa, &p)), portable_g);
            }
            assert_eq!(bits(field.distance_gradient_hessian(&p)), portable);
        }
    }
    for activation in [SMOOTH, Activation::Relu] {
        check::<1>(activation);
        check::<2>(activation);
        check::<3>(activation);
    }
}

/// Gradient and Hessian of the fast path against central differences at `p`.
fn fd_agrees<const D: usize>(field: &MlpSdf<D>, p: &Vector<D>) -> Result<(), TestCaseError> {
    let (_, g, h) = field.distance_gradient_hessian(p);
    let g_fd = fd::gradient(|q| field.distance(q), p, 1e-6);
    prop_assert!((g - g_fd).norm() < 1e-7 * (1.0 + g.norm()));
    let h_fd = fd::jacobian(|q| field.distance_and_gradient(q).1, p, 1e-6);
    prop_assert!((h - h_fd).norm() < 1e-6 * (1.0 + h.norm()));
    Ok(())
}

proptest! {
    #[test]
    fn derivatives_match_finite_differences_2d(x in -2.0..2.0f64, y in -2.0..2.0f64) {
        fd_agrees(&net::<2>(SMOOTH, 1), &Vector2::new(x, y))?;
    }

    #[test]
    fn derivatives_match_finite_differences_3d(
        x in -2.0..2.0f64, y in -2.0..2.0f64, z in -2.0..2.0f64,
    ) {
        fd_agrees(&net::<3>(SMOOTH, 2), &Vector3::new(x, y, z))?;
    }

    #[test]
    fn relu_gradients_match_finite_differences(x in -2.0..2.0f64, y in -2.0..2.0f64) {
        let field = net::<2>(Activation::Relu, 3);
        let p = Vector2::new(x, y);
        let g = field.distance_and_gradient(&p).1;
        let g_fd = fd::gradient(|q| field.distance(q), &p, 1e-7);
        // Piecewise linear: FD is exact unless a kink lies within the stencil.
        prop_assume!((g - g_fd).norm() < 1e-3);
        prop_assert!((g - g_fd).norm() < 1e-6);
    }
}

fn circle_data() -> (Vec<Vector2<f64>>, Vec<f64>, Vec<Vector2<f64>>) {
    let circle = Circle::new(Vector2::new(0.1, 0.0), 0.5).unwrap();
    let points: Vec<Vector2<f64>> = (0..2500)
        .map(|i| Vector2::new((i % 50) as f64 / 24.5 - 1.0, (i / 50) as f64 / 24.5 - 1.0))
        .collect();
    let values = points.iter().map(|p| circle.distance(p)).collect();
    let grads = points
        .iter()
        .map(|p| circle.distance_and_gradient(p).1)
        .collect();
    (points, values, grads)
}

#[test]
fn training_lowers_the_loss_is_seeded_and_learns_the_sign() {
    let (p, v, g) = circle_data();
    let config = TrainConfig {
        hidden: vec![32, 16],
        epochs: 40,
        batch_size: 500,
        learning_rate: 1e-2,
        ..TrainConfig::default()
    };
    let run = || train(&p, &v, &g, Vector2::zeros(), 1.0, &config, |_, _| {}).unwrap();
    let (weights, report) = run();
    assert_eq!(report.steps, 40 * 5);
    let (first, last) = (report.loss_history[0], *report.loss_history.last().unwrap());
    assert!(last < 0.3 * first, "loss {first} -> {last}");
    assert!(
        report.final_components[3] > 0.0,
        "softplus has a tension term"
    );
    let field = MlpSdf::<2>::new(weights.clone()).unwrap();
    for (q, sign) in [
        ((0.1, 0.0), -1.0),
        ((0.3, 0.2), -1.0),
        ((0.9, 0.9), 1.0),
        ((-0.9, 0.0), 1.0),
    ] {
        assert_eq!(
            field.distance(&Vector2::new(q.0, q.1)).signum(),
            sign,
            "at {q:?}"
        );
    }
    assert_eq!(run().0, weights, "same seed, same weights");
}

#[test]
fn bad_inputs_are_typed_errors() {
    let (p, v, g) = circle_data();
    let cfg = TrainConfig {
        epochs: 1,
        ..TrainConfig::default()
    };
    let t = |p: &[Vector2<f64>], v: &[f64], c: &TrainConfig| {
        train(p, v, &g[..p.len()], Vector2::zeros(), 1.0, c, |_, _| {})
    };
    assert!(matches!(
        t(&p[..10], &v[..9], &cfg),
        Err(MlpError::InvalidData(_))
    ));
    let mut nan = v.clone();
    nan[4] = f64::NAN;
    assert!(matches!(t(&p, &nan, &cfg), Err(MlpError::InvalidData(_))));
    for bad in [
        TrainConfig {
            epochs: 0,
            ..cfg.clone()
        },
        TrainConfig {
            learning_rate: -1.0,
            ..cfg.clone()
        },
        TrainConfig {
            near_fraction: 2.0,
            ..cfg.clone()
        },
        TrainConfig {
            hidden: vec![],
            ..cfg.clone()
        },
        TrainConfig {
            loss_weights: [1.0, f64::NAN, 0.0, 0.0],
            ..cfg.clone()
        },
    ] {
        assert!(matches!(t(&p, &v, &bad), Err(MlpError::InvalidConfig(_))));
    }
    // A learning rate that blows up names the epoch.
    let wild = TrainConfig {
        learning_rate: 1e30,
        final_learning_rate: 1e30,
        epochs: 5,
        ..cfg
    };
    assert!(matches!(
        t(&p, &v, &wild),
        Err(MlpError::NonFiniteLoss { .. })
    ));

    let mut w = MlpWeights::initial(2, &[4], SMOOTH, vec![0.0, 0.0], 1.0, 0).unwrap();
    assert!(MlpSdf::<3>::new(w.clone()).is_err());
    w.scale = 0.0;
    assert!(matches!(w.validate(), Err(MlpError::InvalidModel(_))));
    w.scale = 1.0;
    w.layers[0].bias.pop();
    assert!(w.validate().is_err());
    assert!(
        MlpWeights::initial(
            2,
            &[4],
            Activation::Softplus { beta: -1.0 },
            vec![0.0; 2],
            1.0,
            0
        )
        .is_err()
    );
    assert!(MlpWeights::initial(2, &[crate::MAX_WIDTH + 1], SMOOTH, vec![0.0; 2], 1.0, 0).is_err());
}

#[test]
fn operation_counts_of_the_default_network_by_hand() {
    // 2 → 128 → 64 → 32 → 32 → 1, softplus: Σ rows·cols = 11 552.
    let w = MlpWeights::initial(2, &[128, 64, 32, 32], SMOOTH, vec![0.0; 2], 1.0, 1).unwrap();
    let f = MlpSdf::<2>::new(w).unwrap();
    // Value and gradient: 3 streams × 2 × 11 552 = 69 312; 256 hidden units × (softplus
    // 9 + e^y 32 + ln(1 + e) 37, chain rule 2); input 4, value scale 1.
    let g = f.flops(false);
    assert_eq!(g.arithmetic, 69_312 + 256 * 80 + 5);
    assert_eq!(g.library_calls, 0);
    // With the Hessian: 6 streams, 256 × (78 + 2 + 12), input 4, scale 1 + 3.
    let h = f.flops(true);
    assert_eq!(h.arithmetic, 138_624 + 256 * 92 + 8);
    // ReLU: no activation arithmetic beyond the chain rule, no library calls.
    let w = MlpWeights::initial(3, &[8], Activation::Relu, vec![0.0; 3], 1.0, 1).unwrap();
    let r = MlpSdf::<3>::new(w).unwrap().flops(true);
    // 1 + 3 + 6 streams × 2 × (3·8 + 8·1), 8 units × (3 + 24), input 6, scale 1 + 6.
    assert_eq!(r.arithmetic, 10 * 2 * 32 + 8 * 27 + 13);
    assert_eq!(r.library_calls, 0);
}

#[test]
fn the_fast_path_refuses_more_than_three_dimensions() {
    let w = MlpWeights::initial(4, &[8], SMOOTH, vec![0.0; 4], 1.0, 1).unwrap();
    assert!(matches!(
        MlpSdf::<4>::new(w),
        Err(MlpError::InvalidModel(_))
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    // A query is total: any finite point has a finite value, gradient and Hessian.
    #[test]
    fn every_finite_point_has_a_finite_answer(x in any_finite(), y in any_finite()) {
        let field = net::<2>(SMOOTH, 5);
        let p = Vector2::new(x, y);
        let (v, g, h) = field.distance_gradient_hessian(&p);
        prop_assert!(
            v.is_finite() && g.iter().all(|c| c.is_finite()) && h.iter().all(|c| c.is_finite()),
            "{p:?}: {v} {g:?} {h:?}"
        );
        // Beyond the input limit the field is the network's at the clamped point, constant
        // along the clamped axes.
        let clamped = p.map(|c| c.clamp(-crate::INPUT_LIMIT, crate::INPUT_LIMIT));
        if clamped != p {
            let (cv, cg, _) = field.distance_gradient_hessian(&clamped);
            prop_assert_eq!(v, cv);
            for k in 0..2 {
                let expect = if clamped[k] == p[k] { cg[k] } else { 0.0 };
                prop_assert_eq!(g[k], expect, "axis {}", k);
            }
        }
    }
}

/// A 10-input network differentiated along seven of its inputs (the CDF's shape): the fast
/// path agrees with the training graph's forward pass, its derivatives with central
/// differences, and the batched values are the jet's bits.
#[test]
fn along_some_inputs_agrees_with_the_graph_and_finite_differences() {
    let along = [2, 4, 5, 6, 7, 8, 9];
    let offset = (0..10).map(|k| 0.05 * k as f64).collect();
    let weights = MlpWeights::initial(10, &[32, 24, 16], SMOOTH, offset, 1.0, 11).unwrap();
    let field = crate::MlpAlong::<10>::new(weights.clone(), &along).unwrap();
    let points: Vec<Vector<10>> = (0..30)
        .map(|i| Vector::<10>::from_fn(|k, _| ((i * (k + 3)) as f64 * 0.5171).sin() * 1.2))
        .collect();
    let reference = crate::reference_jets_along(&weights, &points, Some(&along)).unwrap();
    let mut values = vec![0.0; points.len()];
    field.values(&points, &mut values);
    for ((p, (v, g, h)), batched) in points.iter().zip(&reference).zip(&values) {
        let jet = field.jet(p, true);
        assert_eq!(
            jet.value.to_bits(),
            batched.to_bits(),
            "batched value at {p:?}"
        );
        assert_eq!(jet.value.to_bits(), field.jet(p, false).value.to_bits());
        assert!((jet.value - v).abs() <= 1e-10, "value at {p:?}");
        let mut idx = 0;
        for (k, gk) in g.iter().enumerate() {
            assert!((jet.grad[k] - gk).abs() <= 1e-10, "gradient at {p:?}");
            for l in k..along.len() {
                assert!((jet.hess[k][l] - h[idx]).abs() <= 1e-10, "Hessian at {p:?}");
                assert_eq!(jet.hess[k][l], jet.hess[l][k]);
                idx += 1;
            }
        }
        // Central differences along each chosen input, of the value and of the gradient.
        let eps = 1e-5;
        for (k, &i) in along.iter().enumerate() {
            let mut up = *p;
            let mut down = *p;
            up[i] += eps;
            down[i] -= eps;
            let (ju, jd) = (field.jet(&up, true), field.jet(&down, true));
            let fd = (ju.value - jd.value) / (2.0 * eps);
            assert!(
                (fd - jet.grad[k]).abs() <= 1e-6,
                "∂/∂x{i}: {fd} vs {}",
                jet.grad[k]
            );
            for l in 0..along.len() {
                let fd = (ju.grad[l] - jd.grad[l]) / (2.0 * eps);
                assert!((fd - jet.hess[l][k]).abs() <= 1e-5, "∂²/∂x{i}: {fd}");
            }
        }
    }
    let bad = |along: &[usize]| crate::MlpAlong::<10>::new(weights.clone(), along).is_err();
    assert!(bad(&[]) && bad(&[1, 1]) && bad(&[10]) && bad(&[0, 1, 2, 3, 4, 5, 6, 7]));
    assert!(crate::MlpAlong::<9>::new(weights.clone(), &[0]).is_err());
}

/// `train_along` fits a field that is a distance in its second input only,
/// `f(a, b) = |b − sin a|`: the gradient it learns along `b` has the target's sign, and its
/// error falls well below the target's spread.
#[test]
fn training_along_one_input_learns_a_distance_in_it() {
    let points: Vec<Vector2<f64>> = (0..1600)
        .map(|i| Vector2::new((i % 40) as f64 / 13.0 - 1.5, (i / 40) as f64 / 13.0 - 1.5))
        .collect();
    let target = |p: &Vector2<f64>| (p.y - p.x.sin()).abs();
    let values: Vec<f64> = points.iter().map(target).collect();
    let grads: Vec<f64> = points.iter().map(|p| (p.y - p.x.sin()).signum()).collect();
    let config = TrainConfig {
        hidden: vec![32, 32],
        activation: Activation::Softplus { beta: 10.0 },
        epochs: 150,
        batch_size: 400,
        learning_rate: 5e-3,
        clamp: 5.0,
        loss_weights: [10.0, 0.1, 0.01, 0.0],
        seed: 3,
        ..TrainConfig::default()
    };
    let (weights, report) = crate::train_along(
        &points,
        &values,
        &grads,
        &[1],
        Vector2::zeros(),
        1.0,
        &config,
        |_, _| {},
    )
    .unwrap();
    assert!(report.loss_history.last() < report.loss_history.first());
    let field = crate::MlpAlong::<2>::new(weights, &[1]).unwrap();
    let mut error = 0.0;
    let mut signs = 0;
    for (p, v) in points.iter().zip(&values) {
        let jet = field.jet(p, false);
        error += (jet.value - v).abs() / points.len() as f64;
        let away = (p.y - p.x.sin()).abs() > 0.2;
        if away && jet.grad[0].signum() != (p.y - p.x.sin()).signum() {
            signs += 1;
        }
    }
    let spread = values.iter().sum::<f64>() / values.len() as f64;
    assert!(
        error < 0.15 * spread,
        "mean error {error} against mean value {spread}"
    );
    assert!(
        signs < 16,
        "{signs} gradients of the wrong sign away from the zero set"
    );
    let bad = crate::train_along(
        &points,
        &values,
        &grads,
        &[2],
        Vector2::zeros(),
        1.0,
        &config,
        |_, _| {},
    );
    assert!(matches!(bad, Err(MlpError::InvalidConfig(_))));
}
