//! The paper's point-cloud pipeline after the camera: keep the points a filter accepts (the
//! robot's own points removed), merge them into a world-frame map, one point per voxel, and
//! answer nearest-point queries through a k-d tree.
//!
//! Each voxel keeps the measured point nearest its centre, not a centroid: the kept points are
//! points the camera saw (on a surface, never in the free space an inside corner's centroid
//! would occupy), and the result does not depend on the order frames arrive in
//! (`docs/decisions/0020-camera-cloud-and-ground-truth.md`).

use std::collections::BTreeMap;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;

/// The paper's voxel edge (m).
pub const VOXEL: f64 = 0.02;

/// A merged, voxel-downsampled cloud in the world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CloudMap {
    voxel: f64,
    cells: BTreeMap<[i64; 3], Point3<f64>>,
}

/// What one merge did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MergeCounts {
    /// Points offered.
    pub offered: usize,
    /// Points the filter removed.
    pub filtered: usize,
    /// Points not finite (dropped).
    pub non_finite: usize,
    /// Voxels new to the map.
    pub new_cells: usize,
}

impl CloudMap {
    /// An empty map with voxels of edge `voxel` (m); `None` unless positive and finite.
    pub fn new(voxel: f64) -> Option<Self> {
        (voxel.is_finite() && voxel > 0.0).then(|| Self {
            voxel,
            cells: BTreeMap::new(),
        })
    }

    /// The voxel edge.
    pub fn voxel(&self) -> f64 {
        self.voxel
    }

    /// The voxel holding `p`.
    pub fn cell(&self, p: &Point3<f64>) -> [i64; 3] {
        // Saturating casts: a point a million kilometres out still lands in some voxel.
        [p.x, p.y, p.z].map(|c| (c / self.voxel).floor() as i64)
    }

    fn centre(&self, cell: &[i64; 3]) -> Point3<f64> {
        let c = cell.map(|i| (i as f64 + 0.5) * self.voxel);
        Point3::new(c[0], c[1], c[2])
    }

    /// Merges `points` (world frame), keeping those `keep` accepts; non-finite points are
    /// dropped and counted.
    pub fn merge(
        &mut self,
        points: impl IntoIterator<Item = Point3<f64>>,
        keep: impl Fn(&Point3<f64>) -> bool,
    ) -> MergeCounts {
        let mut counts = MergeCounts::default();
        for p in points {
            counts.offered += 1;
            if !p.iter().all(|v| v.is_finite()) {
                counts.non_finite += 1;
                continue;
            }
            if !keep(&p) {
                counts.filtered += 1;
                continue;
            }
            let cell = self.cell(&p);
            let centre = self.centre(&cell);
            match self.cells.get_mut(&cell) {
                None => {
                    self.cells.insert(cell, p);
                    counts.new_cells += 1;
                }
                Some(kept) => {
                    let (new, old) = ((p - centre).norm_squared(), (*kept - centre).norm_squared());
                    // Ties go to the lexicographically smaller point: order never matters.
                    if new < old || (new == old && lexically_less(&p, kept)) {
                        *kept = p;
                    }
                }
            }
        }
        counts
    }

    /// Forgets every point (a new skill starts from an empty map, so a door that moved leaves
    /// no ghosts).
    pub fn clear(&mut self) {
        self.cells.clear();
    }

    /// Forgets the points `drop` accepts and says how many: what the map saw of a body that
    /// has since moved (a door the robot opened) would stand in the air as ghosts.
    pub fn forget(&mut self, drop: impl Fn(&Point3<f64>) -> bool) -> usize {
        let before = self.cells.len();
        self.cells.retain(|_, p| !drop(p));
        before - self.cells.len()
    }

    /// How many points (voxels) the map holds.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Whether the map is empty.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// The points, in voxel order (deterministic).
    pub fn points(&self) -> Vec<Point3<f64>> {
        self.cells.values().copied().collect()
    }

    /// A k-d tree over the points, for nearest-point queries; `None` for an empty map.
    pub fn tree(&self) -> Option<NearestPoints> {
        NearestPoints::new(self.points())
    }
}

fn lexically_less(a: &Point3<f64>, b: &Point3<f64>) -> bool {
    (a.x, a.y, a.z) < (b.x, b.y, b.z)
}

/// Points with a k-d tree (`kiddo`) over them.
pub struct NearestPoints {
    points: Vec<Point3<f64>>,
    tree: ImmutableKdTree<f64, 3>,
}

impl std::fmt::Debug for NearestPoints {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NearestPoints")
            .field("points", &self.points.len())
            .finish_non_exhaustive()
    }
}

impl NearestPoints {
    /// The tree over `points`; `None` if there are none or one is not finite.
    pub fn new(points: Vec<Point3<f64>>) -> Option<Self> {
        if points.is_empty() || points.iter().any(|p| p.iter().any(|v| !v.is_finite())) {
            return None;
        }
        let coords: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
        Some(Self {
            tree: ImmutableKdTree::new_from_slice(&coords),
            points,
        })
    }

    /// The points.
    pub fn points(&self) -> &[Point3<f64>] {
        &self.points
    }

    /// The point nearest `x` and its distance.
    pub fn nearest(&self, x: &Point3<f64>) -> (&Point3<f64>, f64) {
        let n = self.tree.nearest_one::<SquaredEuclidean>(&[x.x, x.y, x.z]);
        (&self.points[n.item as usize], n.distance.sqrt())
    }
}

impl crate::Solid {
    /// The solid's surface area (m²).
    pub fn surface_area(&self) -> f64 {
        use std::f64::consts::PI;
        match self {
            crate::Solid::Box(b) => {
                let h = b.half_extents();
                8.0 * (h.x * h.y + h.y * h.z + h.z * h.x)
            }
            crate::Solid::Sphere(s) => 4.0 * PI * s.radius().powi(2),
            crate::Solid::Capsule(c) => {
                4.0 * PI * c.radius() * c.half_length() + 4.0 * PI * c.radius().powi(2)
            }
            crate::Solid::Cylinder(c) => {
                2.0 * PI * c.radius() * (c.radius() + 2.0 * c.half_height())
            }
        }
    }
}

impl crate::PosedScene {
    /// Seeded points on the scene's surface, about one per `spacing²` of every part's area:
    /// random points about each part projected onto it (`p − Γ∇Γ` with the part's exact field),
    /// those inside another part left out (the union's boundary only). The "exact cloud" a
    /// perfect sensor that had seen everything would give.
    pub fn surface_samples(&self, spacing: f64, seed: u64) -> Vec<Point3<f64>> {
        use fields::DistanceField;
        use rand::{Rng, SeedableRng};
        if !(spacing.is_finite() && spacing > 0.0) {
            return Vec::new();
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::new();
        for part in self.parts() {
            let count = (part.solid.surface_area() / (spacing * spacing)).ceil() as usize;
            let r = part.solid.bounding_radius();
            for _ in 0..count {
                let x = nalgebra::Vector3::from_fn(|_, _| rng.random_range(-r..=r));
                let (d, g) = part.solid.distance_and_gradient(&x);
                let world = part.world_from_part * Point3::from(x - g * d);
                if self.distance(&world.coords) >= -1e-9 {
                    out.push(world);
                }
            }
        }
        out
    }
}
