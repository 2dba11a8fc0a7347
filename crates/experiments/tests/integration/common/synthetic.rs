//! A synthetic shape and skill for scenario tests that run without LASA: three straight
//! demonstrations into the origin and an untrained (so nearly linear, contractive) NCDS.

use fields::{Samples, Trajectory, Vector};
use formats::lasa::{Demonstration, Shape};
use nalgebra::Vector2;
use ncds::{Ncds, NcdsWeights, Normalisation};

/// Three straight demonstrations from x = −10 into the origin, 200 samples over 2 s.
pub fn shape() -> Shape {
    let demos = [1.0, 0.0, -1.0]
        .iter()
        .map(|&y0| {
            let states: Vec<Vector<2>> = (0..200)
                .map(|k| {
                    let u = 1.0 - k as f64 / 199.0;
                    Vector2::new(-10.0 * u, y0 * u)
                })
                .collect();
            Demonstration {
                trajectory: Trajectory::uniform(0.0, 0.01, Samples::from_vectors(&states).unwrap())
                    .unwrap(),
                accelerations: Samples::from_vectors(&vec![Vector2::zeros(); 200]).unwrap(),
            }
        })
        .collect();
    Shape {
        name: "Line",
        dt: 0.01,
        demos,
    }
}

/// An untrained NCDS: `G` starts small, so the field is close to `−(ε / time_scale) x`, a
/// contraction into the origin at about 3 /s.
pub fn skill() -> scenario::skill::Skill<2> {
    let norm = Normalisation {
        goal: vec![0.0, 0.0],
        scale: 10.0,
        time_scale: 0.0004,
    };
    scenario::skill::Skill::Ncds(
        Ncds::new(&NcdsWeights::initial(2, &[8, 8], 8, 1e-3, norm, 3).unwrap()).unwrap(),
    )
}
