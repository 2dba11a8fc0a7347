//! The fused loss against candle's composed operations and autodiff, across thread counts,
//! and its bad inputs.

use super::*;
use crate::model::{NcdsWeights, Normalisation};
use crate::quadrature::gauss_legendre_unit;
use crate::train::reference_group_losses;
use candle_core::{DType, Device, Var};
use fields::simd::Isa;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A network whose output layer and biases are large enough for `G` to matter.
fn weights(dim: usize, hidden: &[usize], nodes: usize, seed: u64) -> NcdsWeights {
    let norm = Normalisation {
        goal: vec![0.0; dim],
        scale: 1.0,
        time_scale: 1.0,
    };
    let mut w = NcdsWeights::initial(dim, hidden, nodes, 1e-3, norm, seed).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 7);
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
    w.eps_raw = (0..dim).map(|i| -1.0 + 0.4 * i as f64).collect();
    w
}

/// `n` rows of state, velocity and a group drawn at random from `groups` (so groups
/// interleave and neither is a multiple of the chunk size).
fn batch(dim: usize, n: usize, groups: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .flat_map(|_| {
            let mut row: Vec<f64> = (0..2 * dim).map(|_| rng.random_range(-1.0..1.0)).collect();
            row.push(rng.random_range(0..groups) as f64);
            row
        })
        .collect()
}

fn architecture(w: &NcdsWeights) -> Architecture {
    let (t, nw) = gauss_legendre_unit(std::num::NonZeroUsize::new(w.quadrature_nodes).unwrap());
    let mut sizes = vec![w.dim];
    sizes.extend(w.layers.iter().map(|l| l.rows));
    Architecture {
        dim: w.dim,
        sizes,
        nodes: t,
        node_weights: nw,
    }
}

/// The fused operation's losses and the gradients of `Σ cotangent_g loss_g` for `θ` and the
/// raw `ε`, in `dtype`.
fn fused(
    w: &NcdsWeights,
    rows: &[f64],
    groups: usize,
    cotangent: &[f64],
    dtype: DType,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let dev = Device::Cpu;
    let t = |v: &[f64]| {
        Tensor::from_slice(v, v.len(), &dev)
            .unwrap()
            .to_dtype(dtype)
            .unwrap()
    };
    let flat: Vec<f64> = w
        .layers
        .iter()
        .flat_map(|l| l.weight.iter().chain(&l.bias).copied())
        .collect();
    let theta = Var::from_tensor(&t(&flat)).unwrap();
    let eps_raw = Var::from_tensor(&t(&w.eps_raw)).unwrap();
    let eps = crate::train::eps_of(eps_raw.as_tensor(), w.eps_floor).unwrap();
    let cols = 2 * w.dim + 1;
    let b = t(rows).reshape((rows.len() / cols, cols)).unwrap();
    let losses = b
        .apply_op3(
            theta.as_tensor(),
            &eps,
            FusedLoss::new(architecture(w), groups),
        )
        .unwrap();
    let total = (losses.clone() * t(cotangent)).unwrap().sum_all().unwrap();
    let grads = total.backward().unwrap();
    let get = |v: &Var| -> Vec<f64> {
        grads
            .get(v.as_tensor())
            .unwrap()
            .to_dtype(DType::F64)
            .unwrap()
            .to_vec1()
            .unwrap()
    };
    (
        losses.to_dtype(DType::F64).unwrap().to_vec1().unwrap(),
        get(&theta),
        get(&eps_raw),
    )
}

fn max_rel(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

#[test]
fn losses_and_gradients_match_candle_autodiff() {
    // Three hidden layers of unequal widths, several chunks and tasks per group, D = 2 and 3.
    for (dim, hidden, nodes, n) in [(2, vec![7, 5, 6], 3, 300), (3, vec![9, 4], 5, 70)] {
        let w = weights(dim, &hidden, nodes, dim as u64);
        let rows = batch(dim, n, 2, 11);
        let cot = [0.7, 1.9];
        let (l_ref, t_ref, e_ref) = reference_group_losses(&w, &rows, &cot).unwrap();
        let (l, t, e) = fused(&w, &rows, 2, &cot, DType::F64);
        assert!(l_ref.iter().all(|&v| v > 1e-3), "{l_ref:?}");
        assert!(max_rel(&l, &l_ref) < 1e-12, "{l:?} {l_ref:?}");
        let (dt, de) = (max_rel(&t, &t_ref), max_rel(&e, &e_ref));
        assert!(dt < 1e-11 && de < 1e-11, "θ {dt:e}, ε {de:e}");
        // f32 agrees to its precision (the fast f32 tanh included).
        let (l32, t32, e32) = fused(&w, &rows, 2, &cot, DType::F32);
        assert!(max_rel(&l32, &l_ref) < 1e-5, "{l32:?}");
        let (dt, de) = (max_rel(&t32, &t_ref), max_rel(&e32, &e_ref));
        assert!(dt < 1e-4 && de < 1e-4, "f32: θ {dt:e}, ε {de:e}");
    }
}

#[test]
fn results_do_not_depend_on_the_number_of_threads() {
    let w = weights(2, &[20, 20], 8, 5);
    let rows = batch(2, 700, 2, 3);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| fused(&w, &rows, 2, &[1.0, 0.5], DType::F32))
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
}

#[test]
fn an_empty_group_has_zero_loss_and_gradient() {
    let w = weights(2, &[6], 2, 1);
    let mut rows = batch(2, 40, 1, 2); // every row in group 0
    let (l, t, _) = fused(&w, &rows, 2, &[0.0, 1.0], DType::F64);
    assert_eq!(l[1], 0.0);
    assert!(l[0] > 0.0);
    assert!(t.iter().all(|&v| v == 0.0));
    // Moving one row to group 1 gives it that row's error alone.
    let cols = 5;
    rows[2 * 2] = 1.0;
    let (l, t, _) = fused(&w, &rows, 2, &[0.0, 1.0], DType::F64);
    assert!(l[1] > 0.0 && t.iter().any(|&v| v != 0.0));
    let single: Vec<f64> = rows[..cols].to_vec();
    let (l1, _, _) = fused(&w, &single, 2, &[0.0, 1.0], DType::F64);
    assert_eq!(l1[1], l[1]);
}

#[test]
fn malformed_inputs_are_errors() {
    let w = weights(2, &[6], 2, 1);
    let dev = Device::Cpu;
    let flat: Vec<f64> = w
        .layers
        .iter()
        .flat_map(|l| l.weight.iter().chain(&l.bias).copied())
        .collect();
    let theta = Tensor::from_slice(&flat, flat.len(), &dev).unwrap();
    let eps = Tensor::from_slice(&[0.1, 0.1], 2, &dev).unwrap();
    let op = || FusedLoss::new(architecture(&w), 2);
    let rows = |g: f64| Tensor::from_slice(&[0.1, 0.2, 0.3, 0.4, g], (1, 5), &dev).unwrap();
    assert!(rows(0.0).apply_op3(&theta, &eps, op()).is_ok());
    for g in [2.0, -1.0, 0.5, f64::NAN] {
        let e = rows(g).apply_op3(&theta, &eps, op()).unwrap_err();
        assert!(e.to_string().contains("group"), "{e}");
    }
    let short = theta.narrow(0, 0, flat.len() - 1).unwrap();
    assert!(rows(0.0).apply_op3(&short, &eps, op()).is_err());
    let eps3 = Tensor::from_slice(&[0.1, 0.1, 0.1], 3, &dev).unwrap();
    assert!(rows(0.0).apply_op3(&theta, &eps3, op()).is_err());
    let odd = Tensor::from_slice(&[0.1, 0.2, 0.3, 0.4], (1, 4), &dev).unwrap();
    assert!(odd.apply_op3(&theta, &eps, op()).is_err());
    let f32s = rows(0.0).to_dtype(DType::F32).unwrap();
    assert!(f32s.apply_op3(&theta, &eps, op()).is_err());
}

/// One task's loss and gradient come out bit for bit the same at every instruction-set
/// level, in f32 (training) and f64.
#[test]
fn every_instruction_set_gives_the_same_bits() {
    fn check<T: Real>(cast: fn(f64) -> T) {
        let w = weights(2, &[20, 13], 8, 4);
        let arch = architecture(&w);
        let offsets = arch.offsets();
        let rows: Vec<T> = batch(2, 150, 1, 6).into_iter().map(cast).collect();
        let theta: Vec<T> = w
            .layers
            .iter()
            .flat_map(|l| l.weight.iter().chain(&l.bias).copied())
            .map(cast)
            .collect();
        let eps = [0.01, 0.02];
        let task = Task {
            arch: &arch,
            offsets: &offsets,
            theta: &theta,
            eps: &eps,
            batch: &rows,
            cols: 5,
        };
        let samples: Vec<usize> = (0..150).collect();
        let bits = |p: Partial| {
            let mut b = vec![p.loss.to_bits()];
            b.extend(p.theta.iter().chain(&p.eps).map(|v| v.to_bits()));
            b
        };
        let portable = bits(task.run_at(Isa::Portable, 0, &samples, 0.5));
        assert_eq!(portable.len(), 1 + 389 + 2);
        for isa in Isa::ALL {
            assert_eq!(
                bits(task.run_at(isa, 0, &samples, 0.5)),
                portable,
                "{}",
                isa.name()
            );
        }
    }
    check::<f32>(|v| v as f32);
    check::<f64>(|v| v);
}
