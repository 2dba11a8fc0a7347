//! The cost of one ray against the default kitchen: through the parts' bounding-volume
//! hierarchy and, for reference, every part in turn. The rays fan out from a camera-like
//! point above and in front of the dishwasher, 848 × 480 pixels' worth over 87° × 58°
//! (a D435's field), here 32 × 18 of them.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Unit, Vector3};
use scene::{Scene, SceneState, kitchen};

fn bench(c: &mut Criterion) {
    let scene = Scene::from_spec(kitchen::kitchen()).expect("the kitchen");
    let posed = scene
        .posed(&SceneState::from([
            ("door".to_string(), kitchen::DOOR_MAX),
            ("lower-rack".to_string(), kitchen::RACK_TRAVEL),
        ]))
        .expect("a state within the limits");
    let origin = Vector3::new(0.2, kitchen::DISHWASHER_Y + 0.1, 0.6);
    let (h, v) = (87f64.to_radians(), 58f64.to_radians());
    let rays: Vec<Unit<Vector3<f64>>> = (0..18)
        .flat_map(|i| {
            (0..32).map(move |j| {
                let (a, b) = ((j as f64 / 31.0 - 0.5) * h, (i as f64 / 17.0 - 0.5) * v);
                // Looking forward and down at 45°.
                let look = Vector3::new(1.0, 0.0, -1.0).normalize();
                let right = Vector3::new(0.0, -1.0, 0.0);
                let up = right.cross(&look);
                Unit::new_normalize(look + a.tan() * right + b.tan() * up)
            })
        })
        .collect();
    let hits = rays
        .iter()
        .filter(|d| posed.cast_ray(&origin, d, 3.0).is_some())
        .count();
    assert!(hits > rays.len() / 2, "{hits} of {} rays hit", rays.len());
    c.bench_function("ray_kitchen_bvh", |b| {
        b.iter(|| {
            for d in &rays {
                black_box(posed.cast_ray(&origin, black_box(d), 3.0));
            }
        })
    });
    c.bench_function("ray_kitchen_each_part", |b| {
        b.iter(|| {
            for d in &rays {
                black_box(posed.cast_ray_each(&origin, black_box(d), 3.0));
            }
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
