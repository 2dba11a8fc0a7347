//! Training a tiny NCDS on demonstrations of a known spiral: the loss falls, the learned field
//! reproduces the motion, runs are deterministic, and bad inputs are typed errors.

use fields::{
    ContractiveSystem, IntegrateConfig, OdeSolver, Rk4ThreeEighths, Samples, Trajectory, Vector,
    VectorField,
};
use nalgebra::Vector2;
use ncds::{Ncds, NcdsError, TrainConfig, train};

/// Demonstrations of `x(t) = e^{−t} R(t) x₀` sampled at 200 points over 4 s.
fn spiral_demos() -> Vec<Trajectory> {
    [(3.0, 0.0), (2.6, 1.2), (2.8, -0.9)]
        .iter()
        .map(|&(a, b)| {
            let times: Vec<f64> = (0..200).map(|i| 4.0 * i as f64 / 199.0).collect();
            let flat = times
                .iter()
                .flat_map(|&t| {
                    let (c, s) = (t.cos(), t.sin());
                    let e = (-t).exp();
                    [e * (c * a - s * b), e * (s * a + c * b)]
                })
                .collect();
            Trajectory::new(times, Samples::from_flat(2, flat).unwrap()).unwrap()
        })
        .collect()
}

fn tiny() -> TrainConfig {
    TrainConfig {
        hidden: vec![16, 16],
        quadrature_nodes: 4,
        epochs: 120,
        batch_size: 64,
        decay_every: 60,
        learning_rate: 5e-3,
        resample: Some(100),
        noise_std: 0.005,
        seed: 3,
        ..TrainConfig::default()
    }
}

#[test]
fn a_tiny_model_learns_the_spiral_and_reproduces_it() {
    let demos = spiral_demos();
    let (weights, report) = train(&demos, &tiny(), &mut |_, _| {}).unwrap();
    let first = report.loss_history[0];
    let last = *report.loss_history.last().unwrap();
    assert!(last < first / 10.0, "loss {first} -> {last}");
    let model = Ncds::<2>::new(&weights).unwrap();
    // The goal is the mean of the demonstrations' end points.
    assert!(model.attractor().norm() < 0.1);
    assert!(model.velocity(&model.attractor()).unwrap().norm() < 1e-12);
    let cfg = IntegrateConfig {
        dt: 0.02,
        max_steps: 600,
        stop_speed: None,
    };
    for d in &demos {
        let x0 = Vector::<2>::from_column_slice(d.states().get(0));
        let r = Rk4ThreeEighths
            .integrate(&model, &x0, &cfg)
            .unwrap()
            .trajectory;
        // Mean distance from each rollout point to the nearest demonstration point.
        let near = r
            .states()
            .iter()
            .map(|p| {
                d.states()
                    .iter()
                    .map(|q| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt())
                    .fold(f64::INFINITY, f64::min)
            })
            .sum::<f64>()
            / r.len() as f64;
        assert!(
            near < 0.05 * 3.0,
            "mean distance to the demonstration {near}"
        );
        let end = r.states().vector::<2>(r.len() - 1).unwrap();
        assert!((end - model.attractor()).norm() < 0.01, "ends at {end}");
    }
}

#[test]
fn training_is_deterministic_for_a_seed() {
    let demos = spiral_demos();
    let cfg = TrainConfig {
        epochs: 5,
        ..tiny()
    };
    let (a, ra) = train(&demos, &cfg, &mut |_, _| {}).unwrap();
    let (b, rb) = train(&demos, &cfg, &mut |_, _| {}).unwrap();
    assert_eq!(a, b);
    assert_eq!(ra, rb);
    let (c, _) = train(&demos, &TrainConfig { seed: 4, ..cfg }, &mut |_, _| {}).unwrap();
    assert_ne!(a, c);
}

#[test]
fn progress_is_reported_every_epoch_and_bad_inputs_are_errors() {
    let demos = spiral_demos();
    let mut seen = Vec::new();
    let cfg = TrainConfig {
        epochs: 3,
        ..tiny()
    };
    train(&demos, &cfg, &mut |e, l| seen.push((e, l))).unwrap();
    assert_eq!(seen.iter().map(|s| s.0).collect::<Vec<_>>(), vec![0, 1, 2]);
    assert!(seen.iter().all(|s| s.1.is_finite()));

    assert!(matches!(
        train(&[], &cfg, &mut |_, _| {}),
        Err(NcdsError::InvalidData(_))
    ));
    let still = Trajectory::new(
        vec![0.0, 1.0, 2.0],
        Samples::from_flat(2, vec![1.0; 6]).unwrap(),
    )
    .unwrap();
    assert!(matches!(
        train(&[still], &cfg, &mut |_, _| {}),
        Err(NcdsError::InvalidData(_))
    ));
    let three_d = Trajectory::new(
        vec![0.0, 1.0],
        Samples::from_flat(3, vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0]).unwrap(),
    )
    .unwrap();
    let mixed = vec![demos[0].clone(), three_d];
    assert!(matches!(
        train(&mixed, &cfg, &mut |_, _| {}),
        Err(NcdsError::InvalidData(_))
    ));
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
            hidden: vec![],
            ..cfg.clone()
        },
    ] {
        assert!(train(&demos, &bad, &mut |_, _| {}).is_err());
    }
    // An absurd learning rate makes the loss overflow: reported with its epoch, not NaN weights.
    let wild = TrainConfig {
        learning_rate: 1e30,
        epochs: 50,
        ..cfg
    };
    match train(&demos, &wild, &mut |_, _| {}) {
        Err(NcdsError::NonFiniteLoss { epoch, .. }) => assert!(epoch < 50),
        other => panic!(
            "expected a non-finite loss, got {:?}",
            other.map(|r| r.1.loss_history)
        ),
    }
}

#[test]
fn robot_style_repetition_of_the_final_state_adds_resting_pairs() {
    let demos = spiral_demos();
    let base = ncds::TrainingSet::new(&demos, &tiny()).unwrap();
    let rep = ncds::TrainingSet::new(
        &demos,
        &TrainConfig {
            repeat_final: 20,
            ..tiny()
        },
    )
    .unwrap();
    assert_eq!(rep.len(), base.len() + 3 * 20);
    let n = rep.len();
    assert!(rep.velocities[(n - 1) * 2..].iter().all(|v| *v == 0.0));
    // Normalisation: goal at the mean end point, data within [−1, 1], unit mean step.
    assert!(base.states.iter().all(|v| v.abs() <= 1.0 + 1e-12));
    assert!(base.steps.iter().all(|s| (s - 1.0).abs() < 1e-9));
    let _ = Vector2::<f64>::zeros();
}
