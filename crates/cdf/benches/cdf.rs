//! The field's query costs: one point with its gradient and Hessian, and the minimum over a
//! cloud of 1 000 points (the sign by the robot's hulls included), with the default 32 starts
//! per node and piece on a grid around the points; the same for the distilled network of the
//! default architecture (its cost does not depend on the trained values, so untrained
//! weights stand in, and the bench needs no training).
//!
//! Run on one thread: `RAYON_NUM_THREADS=1 cargo bench -p cdf`.

use std::hint::black_box;

use cdf::{Cdf, CdfCloud, CdfConfig, CdfData, CdfNet, DistillConfig, FEATURES, PointConfigField};
use criterion::{Criterion, criterion_group, criterion_main};
use fields::ConfigDistanceField;
use kinematics_panda::{Panda, RobotHulls, RobotMeshes};
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use sdf_mlp::MlpWeights;

fn bench(c: &mut Criterion) {
    let panda = Panda::new();
    let hulls = RobotHulls::new(&RobotMeshes::new(&panda).expect("the meshes")).expect("hulls");
    let config = CdfConfig {
        r: [0.3, 0.7],
        z: [0.1, 0.6],
        ..CdfConfig::default()
    };
    let data = CdfData::generate(&panda, &hulls, &config, |_, _| {}).expect("the data");
    println!("{} touching prefixes stored", data.stored());
    let grid = data.grid;
    let cdf = Cdf::new(data).expect("the field");
    let q = panda
        .config(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
        .expect("within the limits");
    let p = Point3::new(0.47, 0.12, 0.33);
    c.bench_function("cdf_point", |b| {
        b.iter(|| black_box(cdf.unsigned(black_box(&p), &q).expect("finite")))
    });
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let points: Vec<Point3<f64>> = (0..1000)
        .map(|_| {
            let (r, a, z) = (
                rng.random_range(0.3..0.7),
                rng.random_range(-0.5..0.5),
                rng.random_range(0.1..0.6),
            );
            Point3::new(r * f64::cos(a), r * f64::sin(a), z)
        })
        .collect();
    let cloud = CdfCloud {
        cdf: &cdf,
        panda: &panda,
        hulls: &hulls,
        points: &points,
    };
    c.bench_function("cdf_cloud_1000", |b| {
        b.iter(|| black_box(cloud.distance_grad_hess_q(black_box(&q))))
    });
    let train = DistillConfig::default().train;
    let weights = MlpWeights::initial(
        FEATURES,
        &train.hidden,
        train.activation,
        vec![0.0; FEATURES],
        1.0,
        7,
    )
    .expect("the network's shape");
    let net = CdfNet::new(weights, grid).expect("the network");
    c.bench_function("cdf_net_point", |b| {
        b.iter(|| black_box(net.jet(black_box(&p), &q, true).expect("finite")))
    });
    c.bench_function("cdf_net_point_gradient", |b| {
        b.iter(|| black_box(net.jet(black_box(&p), &q, false).expect("finite")))
    });
    let net_cloud = CdfCloud {
        cdf: &net,
        panda: &panda,
        hulls: &hulls,
        points: &points,
    };
    c.bench_function("cdf_net_cloud_1000", |b| {
        b.iter(|| black_box(net_cloud.distance_grad_hess_q(black_box(&q))))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
