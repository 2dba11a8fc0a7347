//! Forward kinematics (all 13 link poses), one link Jacobian, and the exact mesh distance of a
//! point to the whole robot (ground truth, 11 meshes).

use criterion::{Criterion, criterion_group, criterion_main};
use fields::Vector;
use kinematics_panda::{ARM_JOINTS, Panda, RobotMeshes};
use nalgebra::Point3;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let p = Panda::new();
    let q = p
        .config(&[0.1, -0.785, 0.2, -2.356, 0.1, 1.571, 0.785])
        .expect("ready pose");
    let mut poses = p.forward_kinematics(&Vector::<ARM_JOINTS>::zeros());
    c.bench_function("panda_fk_all_links", |b| {
        b.iter(|| p.forward_kinematics_into(black_box(&q), &mut poses))
    });
    let tcp = p.link("panda_hand_tcp").expect("tcp");
    p.forward_kinematics_into(&q, &mut poses);
    c.bench_function("panda_jacobian_tcp", |b| {
        b.iter(|| p.jacobian(black_box(&poses), tcp))
    });
    let meshes = RobotMeshes::new(&p).expect("vendored meshes");
    let x = Point3::new(0.4, 0.1, 0.3);
    c.bench_function("panda_mesh_distance_point", |b| {
        b.iter(|| meshes.distance(black_box(&poses), black_box(&x)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
