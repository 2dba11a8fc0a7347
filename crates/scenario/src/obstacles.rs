//! The four 2-D benchmark obstacles (Fig. 7) in a canonical frame, and the labelled sample sets
//! that learned distance fields are fitted to and validated on.
//!
//! Every obstacle has size 1 (the longer side of its bounding box) and sits near the origin;
//! fields are fitted on the domain `[−1, 1]²` and moved to a scene by a rigid motion and a
//! uniform scale (decision 0006).

use std::collections::BTreeMap;

use fields::{Arc, Circle, DistanceField, Placed2, Rectangle, Shape2, Triangle};
use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The characteristic size of every canonical obstacle.
pub const SIZE: f64 = 1.0;

/// Lower corner of the fitting domain.
pub const DOMAIN_LOWER: [f64; 2] = [-1.0, -1.0];

/// Upper corner of the fitting domain.
pub const DOMAIN_UPPER: [f64; 2] = [1.0, 1.0];

/// Half-width of the near-surface band, as a fraction of [`SIZE`].
pub const BAND_FRACTION: f64 = 0.1;

/// One of the benchmark obstacles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObstacleKind {
    /// A disc of radius 0.5.
    Circle,
    /// A 1 × 0.6 rectangle.
    Box,
    /// An isosceles triangle, base 1, height 0.9.
    Triangle,
    /// A thick circular arc (concave), the obstacle the paper's methods get stuck in.
    Arc,
}

/// All four, in the paper's order.
pub const ALL_OBSTACLES: [ObstacleKind; 4] = [
    ObstacleKind::Circle,
    ObstacleKind::Box,
    ObstacleKind::Triangle,
    ObstacleKind::Arc,
];

/// The exact parameters of an obstacle, so anyone can rebuild it and check a fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObstacleDescription {
    /// The kind.
    pub kind: ObstacleKind,
    /// A reference point (the circle's and box's centre, the triangle's centroid, the arc's
    /// circle centre).
    pub center: [f64; 2],
    /// Characteristic size (longer side of the bounding box).
    pub size: f64,
    /// Rotation about `center`, radians.
    pub rotation: f64,
    /// The constructor parameters of the `fields` primitive, by name.
    pub parameters: BTreeMap<String, f64>,
}

impl ObstacleKind {
    /// The lower-case name used on the command line and in file names.
    pub fn name(self) -> &'static str {
        match self {
            Self::Circle => "circle",
            Self::Box => "box",
            Self::Triangle => "triangle",
            Self::Arc => "arc",
        }
    }

    /// Parses a name (case-insensitive).
    pub fn parse(name: &str) -> Option<Self> {
        ALL_OBSTACLES
            .into_iter()
            .find(|k| k.name().eq_ignore_ascii_case(name))
    }

    /// The exact field of the canonical obstacle.
    pub fn shape(self) -> Shape2 {
        let ok = "canonical parameters are valid";
        match self {
            Self::Circle => Shape2::Circle(Circle::new(Vector2::zeros(), 0.5).expect(ok)),
            Self::Box => Shape2::Rectangle(Placed2::new(
                Rectangle::new(Vector2::zeros(), Vector2::new(0.5, 0.3)).expect(ok),
                Vector2::zeros(),
                0.0,
            )),
            Self::Triangle => Shape2::Triangle(
                Triangle::new(
                    Vector2::new(-0.5, -0.4),
                    Vector2::new(0.5, -0.4),
                    Vector2::new(0.0, 0.5),
                )
                .expect(ok),
            ),
            Self::Arc => Shape2::Arc(
                Arc::new(
                    Vector2::new(0.0, -0.25),
                    0.42,
                    0.1,
                    std::f64::consts::FRAC_PI_2,
                    0.4 * std::f64::consts::PI,
                )
                .expect(ok),
            ),
        }
    }

    /// The obstacle's exact parameters.
    pub fn description(self) -> ObstacleDescription {
        let p = |pairs: &[(&str, f64)]| -> BTreeMap<String, f64> {
            pairs.iter().map(|(k, v)| (k.to_string(), *v)).collect()
        };
        let (center, parameters) = match self {
            Self::Circle => ([0.0, 0.0], p(&[("radius", 0.5)])),
            Self::Box => (
                [0.0, 0.0],
                p(&[("half_extent_x", 0.5), ("half_extent_y", 0.3)]),
            ),
            Self::Triangle => (
                [0.0, -0.1],
                p(&[
                    ("ax", -0.5),
                    ("ay", -0.4),
                    ("bx", 0.5),
                    ("by", -0.4),
                    ("cx", 0.0),
                    ("cy", 0.5),
                ]),
            ),
            Self::Arc => (
                [0.0, -0.25],
                p(&[
                    ("radius", 0.42),
                    ("half_thickness", 0.1),
                    ("mid_angle", std::f64::consts::FRAC_PI_2),
                    ("half_aperture", 0.4 * std::f64::consts::PI),
                ]),
            ),
        };
        ObstacleDescription {
            kind: self,
            center,
            size: SIZE,
            rotation: 0.0,
            parameters,
        }
    }
}

/// Points labelled with an exact field's value and gradient.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SdfSamples {
    /// The points.
    pub points: Vec<Vector2<f64>>,
    /// `Γ` at each point.
    pub values: Vec<f64>,
    /// `∇Γ` at each point.
    pub gradients: Vec<Vector2<f64>>,
}

impl SdfSamples {
    fn push(&mut self, field: &impl DistanceField<2>, p: Vector2<f64>) {
        let (v, g) = field.distance_and_gradient(&p);
        self.points.push(p);
        self.values.push(v);
        self.gradients.push(g);
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

fn domain() -> (Vector2<f64>, Vector2<f64>) {
    (Vector2::from(DOMAIN_LOWER), Vector2::from(DOMAIN_UPPER))
}

/// The training set: a `per_axis × per_axis` grid over the domain (400 × 400 = 160 000 as in
/// the paper), corners included.
pub fn training_grid(field: &impl DistanceField<2>, per_axis: usize) -> SdfSamples {
    let (lo, hi) = domain();
    let mut s = SdfSamples::default();
    let k = per_axis.max(2);
    for j in 0..k {
        for i in 0..k {
            let t = Vector2::new(i as f64, j as f64) / (k - 1) as f64;
            s.push(field, lo + (hi - lo).component_mul(&t));
        }
    }
    s
}

/// The validation set, drawn independently of the grid: `uniform` points uniform over the
/// domain and `near` points uniform over the band `|Γ| < BAND_FRACTION · SIZE` (by rejection).
pub fn validation_set(
    field: &impl DistanceField<2>,
    uniform: usize,
    near: usize,
    seed: u64,
) -> SdfSamples {
    let (lo, hi) = domain();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let draw = |rng: &mut ChaCha8Rng| {
        Vector2::new(rng.random_range(lo.x..hi.x), rng.random_range(lo.y..hi.y))
    };
    let mut s = SdfSamples::default();
    for _ in 0..uniform {
        let p = draw(&mut rng);
        s.push(field, p);
    }
    let band = BAND_FRACTION * SIZE;
    let mut kept = 0;
    while kept < near {
        let p = draw(&mut rng);
        if field.distance(&p).abs() < band {
            s.push(field, p);
            kept += 1;
        }
    }
    s
}

/// RBF centres per axis of the benchmark Hilbert maps (a grid over the fitting domain).
pub const HM_CENTRES_PER_AXIS: usize = 20;

/// Training grid points per axis of the benchmark Hilbert maps.
pub const HM_GRID_PER_AXIS: usize = 100;

/// Fits the Hilbert map of a benchmark obstacle in its canonical frame: labels from the exact
/// primitive's sign on a [`HM_GRID_PER_AXIS`]² grid, [`HM_CENTRES_PER_AXIS`]² centres, the
/// `baselines` defaults otherwise. Deterministic.
pub fn fit_hilbert_map(
    obstacle: ObstacleKind,
) -> anyhow::Result<(baselines::HilbertMap<2>, baselines::FitSummary)> {
    use anyhow::Context;
    let grid = training_grid(&obstacle.shape(), HM_GRID_PER_AXIS);
    let occupied: Vec<bool> = grid.values.iter().map(|v| *v < 0.0).collect();
    let config = baselines::HilbertConfig {
        centres_per_axis: HM_CENTRES_PER_AXIS,
        ..baselines::HilbertConfig::over(Vector2::from(DOMAIN_LOWER), Vector2::from(DOMAIN_UPPER))
    };
    baselines::HilbertMap::fit(&grid.points, &occupied, &config)
        .with_context(|| format!("fitting the Hilbert map of the {}", obstacle.name()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canonical_obstacles_have_size_one_and_fit_the_domain_with_margin() {
        for kind in ALL_OBSTACLES {
            let shape = kind.shape();
            let grid = training_grid(&shape, 201);
            let inside: Vec<_> = (0..grid.len()).filter(|&i| grid.values[i] < 0.0).collect();
            let (mut lo, mut hi) = (Vector2::repeat(f64::MAX), Vector2::repeat(f64::MIN));
            for &i in &inside {
                lo = lo.inf(&grid.points[i]);
                hi = hi.sup(&grid.points[i]);
            }
            let extent = (hi - lo).max();
            assert!((extent - SIZE).abs() < 0.03, "{}: {extent}", kind.name());
            // The level set Γ = 0.3 stays inside the domain (contours are closed).
            let edge = grid
                .points
                .iter()
                .zip(&grid.values)
                .filter(|(p, _)| p.amax() > 0.999)
                .map(|(_, v)| *v)
                .fold(f64::MAX, f64::min);
            assert!(edge > 0.3, "{}: {edge}", kind.name());
            assert_eq!(ObstacleKind::parse(&kind.name().to_uppercase()), Some(kind));
        }
    }

    #[test]
    fn sample_sets_have_the_requested_sizes_and_are_seeded() {
        let shape = ObstacleKind::Arc.shape();
        assert_eq!(training_grid(&shape, 400).len(), 160_000);
        let v = validation_set(&shape, 100, 50, 3);
        assert_eq!(v.len(), 150);
        assert!(v.values[100..].iter().all(|d| d.abs() < 0.1));
        assert_eq!(v, validation_set(&shape, 100, 50, 3));
        assert_ne!(v, validation_set(&shape, 100, 50, 4));
    }
}
