//! The robot distance field at n = 14: one point (value + ∇x + ∇q), one point with the joint
//! Hessian, and the closest of a 1000-point cloud — with seeded random weights (the cost of a
//! single evaluation does not depend on them) and with a quick real fit (3 500 samples per link;
//! the cloud search prunes with bounds from the weights, so its cost depends on them: fitted
//! n = 14 weights oscillate, down to −0.1…−0.9 on the box faces, and prune almost nothing) —
//! and nearest point first through a k-d tree (decision 0013).

use criterion::{Criterion, criterion_group, criterion_main};
use fields::ConfigDistanceField;
use kinematics_panda::{
    LinkSdf, NearestFirstCloud, NearestFirstDistance, Panda, RdfConfig, RobotMeshes, RobotSdf,
    link_box,
};
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sdf_bp::BernsteinSdf;
use std::hint::black_box;

/// `n` seeded points in front of the robot.
fn cloud_in_front(rng: &mut ChaCha8Rng, n: usize) -> Vec<Point3<f64>> {
    (0..n)
        .map(|_| {
            Point3::new(
                rng.random_range(0.2..0.9),
                rng.random_range(-0.5..0.5),
                rng.random_range(0.0..0.8),
            )
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let p = Panda::new();
    let meshes = RobotMeshes::new(&p).expect("vendored meshes");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let links: Vec<LinkSdf> = meshes
        .links()
        .iter()
        .map(|m| {
            let (lo, hi) = link_box(m, 0.03);
            let w: Vec<f64> = (0..14 * 14 * 14)
                .map(|_| rng.random_range(-0.1..0.2))
                .collect();
            LinkSdf {
                link: m.link,
                field: BernsteinSdf::new(14, lo, hi, w).expect("valid"),
            }
        })
        .collect();
    // Building the field: the links' cell bounds (de Casteljau subdivisions), once per load.
    c.bench_function("rdf_n14_from_links", |b| {
        b.iter(|| RobotSdf::from_links(black_box(links.clone())).expect("links"))
    });
    let rdf = RobotSdf::from_links(links).expect("links");
    let q = p
        .config(&[0.1, -0.785, 0.2, -2.356, 0.1, 1.571, 0.785])
        .expect("ready");
    let poses = p.forward_kinematics(&q);
    let x = Point3::new(0.4, 0.1, 0.3);
    c.bench_function("rdf_n14_point", |b| {
        b.iter(|| rdf.query(&p, black_box(&poses), black_box(&x)))
    });
    c.bench_function("rdf_n14_point_with_hessian", |b| {
        b.iter(|| rdf.query_with_hessian(&p, black_box(&poses), black_box(&x)))
    });
    let cloud = cloud_in_front(&mut rng, 1000);
    c.bench_function("rdf_n14_cloud_1000_closest", |b| {
        b.iter(|| rdf.cloud_query(&p, black_box(&poses), black_box(&cloud)))
    });
    // The batch path: 10 000 points, the exact search on one core and over blocks on all.
    let big = cloud_in_front(&mut rng, 10_000);
    c.bench_function("rdf_n14_cloud_10000_closest", |b| {
        b.iter(|| rdf.cloud_query(&p, black_box(&poses), black_box(&big)))
    });
    // The same search over runs made once (the steps of a period share them).
    let runs = kinematics_panda::CloudRuns::new(&big);
    c.bench_function("rdf_n14_cloud_10000_closest_runs", |b| {
        b.iter(|| rdf.cloud_query_runs(&p, black_box(&poses), black_box(&runs)))
    });
    c.bench_function("rdf_n14_cloud_10000_closest_par", |b| {
        b.iter(|| rdf.cloud_query_par(&p, black_box(&poses), black_box(&big)))
    });
    let quick = RdfConfig {
        near_samples: 2_500,
        uniform_samples: 1_000,
        ..RdfConfig::default()
    };
    let (fitted, _) = RobotSdf::fit(&meshes, &quick, |_, _| {}).expect("fit");
    c.bench_function("rdf_n14_fitted_point", |b| {
        b.iter(|| fitted.query(&p, black_box(&poses), black_box(&x)))
    });
    c.bench_function("rdf_n14_fitted_cloud_1000_closest", |b| {
        b.iter(|| fitted.cloud_query(&p, black_box(&poses), black_box(&cloud)))
    });
    // Nearest point first: the k-d tree from 16 surface samples per link, then the field with
    // its joint Hessian at the chosen point (what one flow generator evaluation needs).
    let nearest_cloud =
        NearestFirstCloud::new(&meshes, cloud.clone(), 16, 0).expect("a valid cloud");
    let nearest = NearestFirstDistance {
        panda: &p,
        rdf: &fitted,
        cloud: &nearest_cloud,
    };
    c.bench_function("rdf_n14_fitted_cloud_1000_nearest_first_jet", |b| {
        b.iter(|| nearest.distance_grad_hess_q(black_box(&q)))
    });
    c.bench_function("cloud_1000_nearest_to_176_samples", |b| {
        b.iter(|| nearest_cloud.nearest(black_box(&poses)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
