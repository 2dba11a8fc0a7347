//! The distilled network: its joint derivatives against finite differences, its batched
//! values against its own jets, the cloud's minimum over it, bad input, and a tiny
//! distillation that must beat the best constant on fresh samples.

use fields::{ConfigDistanceField, Vector};
use kinematics_panda::ARM_JOINTS;
use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sdf_mlp::{Activation, MlpWeights, TrainConfig};

use crate::net::sample;
use crate::tests::{ready, robot, small_data};
use crate::{
    Cdf, CdfCloud, CdfError, CdfNearestFirst, CdfNet, DistillConfig, FEATURES, NO_TOUCH,
    PointConfigField, distill, distillation_samples, train_distilled,
};

type Q = Vector<ARM_JOINTS>;

/// An untrained network over the small grid (random weights are as good as any for the
/// derivative checks).
fn random_net() -> CdfNet {
    let weights = MlpWeights::initial(
        FEATURES,
        &[24, 16],
        Activation::Softplus { beta: 4.0 },
        vec![0.0; FEATURES],
        1.0,
        5,
    )
    .unwrap();
    CdfNet::new(weights, small_data().grid).unwrap()
}

fn configs() -> Vec<Q> {
    let mut q2 = ready();
    q2[0] = 1.1;
    q2[3] = -1.2;
    let mut q3 = ready();
    q3[0] = -2.0;
    q3[5] = 2.9;
    vec![ready(), q2, q3]
}

fn points() -> Vec<Point3<f64>> {
    [0.3, 2.0, -2.9]
        .iter()
        .map(|&a: &f64| Point3::new(0.5 * a.cos(), 0.5 * a.sin(), 0.41))
        .collect()
}

#[test]
fn the_joint_gradient_and_hessian_are_the_finite_differences_of_the_network() {
    let net = random_net();
    let eps = 1e-5;
    for p in points() {
        for q in configs() {
            let jet = net.jet(&p, &q, true).unwrap();
            assert!(jet.distance != NO_TOUCH);
            for i in 0..ARM_JOINTS {
                let (mut up, mut down) = (q, q);
                up[i] += eps;
                down[i] -= eps;
                let (ju, jd) = (
                    net.jet(&p, &up, true).unwrap(),
                    net.jet(&p, &down, true).unwrap(),
                );
                let fd = (ju.distance - jd.distance) / (2.0 * eps);
                assert!(
                    (fd - jet.grad[i]).abs() <= 1e-6 * (1.0 + fd.abs()),
                    "∂/∂q{} at {p:?}: {fd} against {}",
                    i + 1,
                    jet.grad[i]
                );
                for k in 0..ARM_JOINTS {
                    let fd = (ju.grad[k] - jd.grad[k]) / (2.0 * eps);
                    assert!(
                        (fd - jet.hess[(k, i)]).abs() <= 1e-5 * (1.0 + fd.abs()),
                        "∂²/∂q{}∂q{}: {fd} against {}",
                        k + 1,
                        i + 1,
                        jet.hess[(k, i)]
                    );
                }
            }
            // Without the Hessian: the same value and gradient, a zero Hessian.
            let plain = net.jet(&p, &q, false).unwrap();
            assert_eq!(plain.distance.to_bits(), jet.distance.to_bits());
            assert_eq!(plain.grad, jet.grad);
            assert!(plain.hess.iter().all(|h| *h == 0.0));
        }
    }
}

#[test]
fn batched_values_are_the_jets_and_beyond_the_grid_nothing_is_known() {
    let net = random_net();
    let q = configs()[1];
    // 150 points: across the batches of 64, some beyond the grid in r or z.
    let cloud: Vec<Point3<f64>> = (0..150)
        .map(|k| {
            let a = k as f64 * 0.37;
            let r = 0.40 + 0.002 * (k % 90) as f64;
            let z = if k % 7 == 0 {
                0.6
            } else {
                0.37 + 0.0005 * k as f64
            };
            Point3::new(r * a.cos(), r * a.sin(), z)
        })
        .collect();
    let mut values = vec![0.0; cloud.len()];
    net.values(&cloud, &q, &mut values);
    let mut beyond = 0;
    for (p, v) in cloud.iter().zip(&values) {
        let jet = net.jet(p, &q, false).unwrap();
        assert_eq!(v.to_bits(), jet.distance.to_bits(), "at {p:?}");
        if net.features(p, &q).is_none() {
            beyond += 1;
            assert_eq!(*v, NO_TOUCH);
            assert_eq!(jet.grad, Q::zeros());
        }
    }
    assert!(beyond > 10 && beyond < 140, "{beyond} beyond the grid");
}

#[test]
fn the_cloud_over_the_network_is_its_minimum_with_the_nearest_points_derivatives() {
    let net = random_net();
    let r = robot();
    let cloud = points();
    let field = CdfCloud {
        cdf: &net,
        panda: &r.panda,
        hulls: &r.hulls,
        points: &cloud,
    };
    for q in configs() {
        let (d, g, h) = field.distance_grad_hess_q(&q);
        let jets: Vec<_> = cloud
            .iter()
            .map(|p| net.jet(p, &q, true).unwrap())
            .collect();
        let nearest = jets
            .iter()
            .min_by(|a, b| a.distance.total_cmp(&b.distance))
            .unwrap();
        assert_eq!((d, g, h), (nearest.distance, nearest.grad, nearest.hess));
        assert_eq!(field.distance_and_grad_q(&q), (d, g));
    }
}

#[test]
fn bad_input_to_the_network_is_refused() {
    let net = random_net();
    let p = points()[0];
    let mut q = ready();
    q[2] = f64::NAN;
    assert_eq!(
        net.jet(&p, &q, true),
        Err(CdfError::NonFinite("configuration"))
    );
    assert_eq!(
        net.jet(&Point3::new(f64::INFINITY, 0.0, 0.4), &ready(), true),
        Err(CdfError::NonFinite("point"))
    );
    let mut out = [0.0; 3];
    net.values(&points(), &q, &mut out);
    assert_eq!(out, [NO_TOUCH; 3]);
    // Weights of another input dimension, a ReLU network, no samples.
    let three = MlpWeights::initial(3, &[8], Activation::Relu, vec![0.0; 3], 1.0, 1).unwrap();
    assert!(matches!(
        CdfNet::new(three, small_data().grid),
        Err(CdfError::Mismatch(_))
    ));
    let r = robot();
    let teacher = Cdf::new(small_data().clone()).unwrap();
    let relu = DistillConfig {
        train: TrainConfig {
            activation: Activation::Relu,
            ..DistillConfig::default().train
        },
        ..DistillConfig::default()
    };
    assert!(matches!(
        distill(&teacher, &r.panda, &r.hulls, &relu, |_, _| {}),
        Err(CdfError::Config(_))
    ));
    let none = DistillConfig {
        samples: 0,
        ..DistillConfig::default()
    };
    assert!(matches!(
        distill(&teacher, &r.panda, &r.hulls, &none, |_, _| {}),
        Err(CdfError::Config(_))
    ));
}

#[test]
fn a_tiny_distillation_learns_its_signed_labels_and_repeats() {
    let r = robot();
    let teacher = Cdf::new(small_data().clone())
        .unwrap()
        .with_estimate(crate::Estimate::Trusted(0.5));
    let config = DistillConfig {
        samples: 20_000,
        train: TrainConfig {
            hidden: vec![64, 64],
            epochs: 20,
            batch_size: 1000,
            learning_rate: 3e-3,
            final_learning_rate: 1e-4,
            ..DistillConfig::default().train
        },
        ..DistillConfig::default()
    };
    let samples = distillation_samples(&teacher, &r.panda, &r.hulls, &config).unwrap();
    assert_eq!(samples.values.len(), 20_000);
    assert_eq!(samples.grads.len(), 7 * 20_000);
    assert!(samples.near > 5000, "{} near", samples.near);
    let (net, report) = train_distilled(&teacher, &samples, &config, |_, _| {}).unwrap();
    let history = &report.loss_history;
    assert!(history.last().unwrap() < &(0.5 * history[0]), "{history:?}");
    // The first near samples again (the same seed and streams as the training set): their
    // labels are signed by the hulls, no farther than the teacher's distance (nearer where
    // the touching configuration they were drawn from reads nearer), and the network has learned
    // them better than the best constant does (their median; a wrong feature or sign would
    // leave it far worse). Both are clamped as the loss clamps them. At this size the margin
    // is small (0.87 of the median's error): the tiny grid's teacher is a few hundred cones in
    // seven dimensions; `fit-cdf` measures the real network against the reference.
    let c = |v: f64| v.clamp(-config.train.clamp, config.train.clamp);
    let shape = net.clone();
    let again: Vec<_> = (0..400u64)
        .map(|k| {
            let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
            rng.set_stream(k);
            sample(
                &teacher,
                &r.panda,
                &r.hulls,
                &shape,
                true,
                config.noise,
                &mut rng,
            )
            .unwrap()
        })
        .collect();
    let (mut inside, mut nearer) = (0, 0);
    for s in &again {
        let u = teacher.unsigned(&s.p, &s.q).unwrap();
        let poses = r.panda.forward_kinematics(&s.q);
        let sign = if r.hulls.posed(&poses).point_distance(&s.p).0 < 0.0 {
            inside += 1;
            -1.0
        } else {
            1.0
        };
        assert_eq!(s.value.signum(), sign);
        assert!(
            s.value.abs() <= u.distance,
            "{} against {}",
            s.value,
            u.distance
        );
        if s.value.abs() < u.distance {
            nearer += 1;
            assert!((s.grad.norm() - 1.0).abs() < 1e-9);
        } else {
            assert_eq!((s.value, s.grad), (sign * u.distance, u.grad * sign));
        }
        assert_eq!(Some(s.x), net.features(&s.p, &s.q));
    }
    assert!(inside > 0, "some near samples are inside the robot");
    assert!(
        nearer > 0 && nearer < 400,
        "{nearer} of 400 read nearer from their own origin"
    );
    // A uniform sample is labelled with the teacher's distance itself.
    for k in 0..20u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        rng.set_stream(k);
        let s = sample(
            &teacher,
            &r.panda,
            &r.hulls,
            &shape,
            false,
            config.noise,
            &mut rng,
        )
        .unwrap();
        let u = teacher.unsigned(&s.p, &s.q).unwrap();
        assert_eq!(s.value.abs(), u.distance);
    }
    let mut targets: Vec<f64> = again.iter().map(|s| c(s.value)).collect();
    targets.sort_by(f64::total_cmp);
    let median = targets[targets.len() / 2];
    let constant: f64 = again.iter().map(|s| (c(s.value) - median).abs()).sum();
    let learned: f64 = again
        .iter()
        .map(|s| (c(net.jet(&s.p, &s.q, false).unwrap().distance) - c(s.value)).abs())
        .sum();
    assert!(
        learned < 0.95 * constant,
        "network {learned:.2} against the median's {constant:.2} (sums over 400 samples)"
    );
    // The same settings give the same network.
    let (twice, _) = distill(&teacher, &r.panda, &r.hulls, &config, |_, _| {}).unwrap();
    assert_eq!(twice.weights(), net.weights());
}

#[test]
fn nearest_point_first_asks_the_field_at_the_cloud_point_nearest_the_robot() {
    let net = random_net();
    let r = robot();
    let meshes = kinematics_panda::RobotMeshes::new(&r.panda).unwrap();
    let cloud_points = points();
    let cloud =
        kinematics_panda::NearestFirstCloud::new(&meshes, cloud_points.clone(), 8, 3).unwrap();
    let field = CdfNearestFirst {
        cdf: &net,
        panda: &r.panda,
        hulls: &r.hulls,
        cloud: &cloud,
    };
    let teacher = Cdf::new(small_data().clone()).unwrap();
    let stored = CdfNearestFirst {
        cdf: &teacher,
        panda: &r.panda,
        hulls: &r.hulls,
        cloud: &cloud,
    };
    let mut chosen = std::collections::BTreeSet::new();
    for q in configs() {
        let poses = r.panda.forward_kinematics(&q);
        let (k, _) = cloud.nearest(&poses);
        chosen.insert(k);
        let p = cloud_points[k];
        let jet = net.jet(&p, &q, true).unwrap();
        assert_eq!(
            field.distance_grad_hess_q(&q),
            (jet.distance, jet.grad, jet.hess)
        );
        assert_eq!(field.distance_and_grad_q(&q), (jet.distance, jet.grad));
        // The unsigned field is signed by the hulls, as the cloud signs it.
        let u = teacher.unsigned(&p, &q).unwrap();
        let inside = r.hulls.posed(&poses).point_distance(&p).0 < 0.0;
        let sign = if inside { -1.0 } else { 1.0 };
        assert_eq!(
            stored.distance_and_grad_q(&q),
            (sign * u.distance, u.grad * sign)
        );
    }
    assert!(!chosen.is_empty());
}
