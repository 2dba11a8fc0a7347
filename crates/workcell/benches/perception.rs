//! The perception loop's steps on one core, in the open kitchen with the hand over the door:
//! a wrist-camera frame (212 × 120 and 848 × 480, D435 noise, the robot's own links in the
//! image; casting every piece, and with the hand's self view cast once), the robot filter and
//! merge of a 212 × 120 frame (and apart: the filter with and without its boxes, the merge
//! into a map that holds the frame already), building the k-d tree, one nearest-point query,
//! the robot field's exact minimum over a kitchen-wide map (its points in the map's order and
//! mixed), and one ground-truth distance `Γ_true(q)`.
//!
//! Run on one thread to measure one core: `RAYON_NUM_THREADS=1 cargo bench -p workcell`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use kinematics_panda::{Panda, RdfConfig, RobotHulls, RobotMeshes, RobotSdf};
use nalgebra::Point3;
use scene::{CloudMap, DepthCamera, Intrinsics, RayTarget, Scene, SceneState, VOXEL, kitchen};
use workcell::{RobotFilter, SceneTruth, WristCamera, filter_and_merge, merge_frame};

fn bench(c: &mut Criterion) {
    let panda = Panda::new();
    let meshes = RobotMeshes::new(&panda).expect("the meshes");
    let hulls = RobotHulls::new(&meshes).expect("the hulls");
    // The robot field at the paper's degree (n = 14) with fewer samples: its query cost is
    // that of the full fit.
    let config = RdfConfig {
        near_samples: 6_000,
        uniform_samples: 2_000,
        ..RdfConfig::default()
    };
    let (rdf, _) = RobotSdf::fit(&meshes, &config, |_, _| {}).expect("the fit");
    let scene = Scene::from_spec(kitchen::kitchen()).expect("the kitchen");
    let posed = scene
        .posed(&SceneState::from([("door".to_string(), kitchen::DOOR_MAX)]))
        .expect("the open door");
    let q = panda
        .config(&[-0.8, 0.2, 0.0, -1.9, 0.0, 2.1, 0.0])
        .expect("within the limits");
    let poses = panda.forward_kinematics(&q);
    let robot = hulls.posed(&poses);
    let full = WristCamera::d435(&panda, 1).expect("the hand");
    let small = WristCamera {
        camera: DepthCamera {
            intrinsics: Intrinsics::d435().decimated(4).expect("212 × 120"),
            ..full.camera
        },
        ..full.clone()
    };
    c.bench_function("frame_212x120", |b| {
        b.iter(|| black_box(small.render(&poses, &posed, &robot, 0).expect("a frame")))
    });
    c.bench_function("frame_848x480", |b| {
        b.iter(|| black_box(full.render(&poses, &posed, &robot, 0).expect("a frame")))
    });
    // What the camera sees of the hand and fingers is the same in every frame: cast once.
    let small_self = small.self_view(&panda, &hulls).expect("the self view");
    let full_self = full.self_view(&panda, &hulls).expect("the self view");
    c.bench_function("frame_212x120_self_view", |b| {
        b.iter(|| {
            black_box(
                small
                    .render_with_self(&panda, &poses, &posed, &robot, &small_self, 0)
                    .expect("a frame"),
            )
        })
    });
    c.bench_function("frame_848x480_self_view", |b| {
        b.iter(|| {
            black_box(
                full.render_with_self(&panda, &poses, &posed, &robot, &full_self, 0)
                    .expect("a frame"),
            )
        })
    });
    // The scene alone: what the robot's moving links add is the rest.
    for (name, camera) in [("212x120", &small), ("848x480", &full)] {
        let pose = camera.world_from_camera(&poses);
        c.bench_function(&format!("frame_{name}_scene_only"), |b| {
            b.iter(|| {
                black_box(
                    camera
                        .camera
                        .render(&pose, &[&posed as &dyn RayTarget], 0)
                        .expect("a frame"),
                )
            })
        });
    }
    let image = small.render(&poses, &posed, &robot, 0).expect("a frame");
    let points = image.points(&small.world_from_camera(&poses));
    let filter = RobotFilter::new(&rdf, &panda, &poses, &robot, 0.015).expect("a margin");
    c.bench_function("filter_and_merge_212x120", |b| {
        b.iter(|| {
            let mut map = CloudMap::new(VOXEL).expect("a voxel");
            black_box(filter_and_merge(&mut map, &points, &filter));
        })
    });
    // Its parts: the filter's decisions, the learned field asked for every point (no box
    // test), and the merge of the kept points into a map that already holds the frame.
    c.bench_function("robot_filter_212x120", |b| {
        b.iter(|| black_box(points.iter().filter(|(p, _)| filter.keep(p)).count()))
    });
    c.bench_function("robot_filter_212x120_no_boxes", |b| {
        b.iter(|| {
            black_box(
                points
                    .iter()
                    .filter(|(p, _)| filter.learned_keep(p))
                    .count(),
            )
        })
    });
    // The same decisions as the filter made them before `RobotSdf::within`: the same boxes,
    // and inside them the field's minimum with its gradients.
    let boxes: Vec<_> = robot
        .boxes()
        .map(|(_, b)| {
            parry3d_f64::bounding_volume::BoundingVolume::loosened(&b, 0.015 + workcell::BOX_SLACK)
        })
        .collect();
    c.bench_function("robot_filter_212x120_by_query", |b| {
        b.iter(|| {
            black_box(
                points
                    .iter()
                    .filter(|(p, _)| {
                        let q = parry3d_f64::math::Vector::new(p.x, p.y, p.z);
                        !boxes.iter().any(|b| b.contains_local_point(q))
                            || rdf.query(&panda, &poses, p).distance > 0.015
                    })
                    .count(),
            )
        })
    });
    let mut map = CloudMap::new(VOXEL).expect("a voxel");
    merge_frame(&mut map, &points, &filter, &robot);
    let kept: Vec<Point3<f64>> = points
        .iter()
        .filter(|(p, _)| filter.keep(p))
        .map(|(p, _)| *p)
        .collect();
    c.bench_function("merge_212x120_again", |b| {
        b.iter(|| black_box(map.clone().merge(kept.iter().copied(), |_| true)))
    });
    c.bench_function("map_clone", |b| b.iter(|| black_box(map.clone())));
    c.bench_function("kd_tree_build", |b| b.iter(|| black_box(map.tree())));
    let tree = map.tree().expect("points");
    let x = Point3::new(0.4, -0.4, 0.3);
    c.bench_function("nearest_point", |b| {
        b.iter(|| black_box(tree.nearest(black_box(&x))))
    });
    // The robot field's exact minimum over a kitchen-wide map (the kitchen's surfaces
    // sampled every 1.5 cm, merged into 2 cm voxels, as the study's exact cloud): the points
    // in the map's order, whose runs the search skips whole; the same points reversed within
    // each run of 256 (about as local: the same runs are visited, with nearly the same
    // bounds, only the order within a run differs); and the same points shuffled (seeded),
    // whose runs of 16 span the kitchen.
    let mut kitchen_map = CloudMap::new(VOXEL).expect("a voxel");
    kitchen_map.merge(posed.surface_samples(0.015, 1), |_| true);
    let ordered = kitchen_map.points();
    let mut mixed = ordered.clone();
    for chunk in mixed.chunks_mut(256) {
        let n = chunk.len();
        let (even, odd): (Vec<_>, Vec<_>) = (0..n).partition(|i| i % 2 == 0);
        let order: Vec<Point3<f64>> = even
            .iter()
            .chain(odd.iter().rev())
            .map(|&i| chunk[i])
            .collect();
        chunk.copy_from_slice(&order);
    }
    let mut shuffled = ordered.clone();
    {
        use rand::SeedableRng;
        use rand::seq::SliceRandom;
        shuffled.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(1));
    }
    for (name, cloud) in [
        ("map_order", &ordered),
        ("runs_mixed", &mixed),
        ("shuffled", &shuffled),
    ] {
        c.bench_function(&format!("rdf_cloud_query_kitchen_{name}"), |b| {
            b.iter(|| black_box(rdf.cloud_query(&panda, &poses, black_box(cloud))))
        });
    }
    println!("the kitchen-wide map: {} points", ordered.len());
    let base = panda.link("panda_link0").expect("the base");
    let truth = SceneTruth::new(&scene, &posed, &[base]).expect("the truth");
    c.bench_function("gamma_true", |b| {
        b.iter(|| {
            let robot = hulls.posed(black_box(&poses));
            black_box(truth.clearance(&robot))
        })
    });
    println!(
        "212 × 120: {} valid pixels, {} in the map ({} robot points)",
        image.valid(),
        map.len(),
        image
            .seen
            .iter()
            .filter(|s| **s == workcell::SEEN_ROBOT)
            .count()
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
