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
    cells: BTreeMap<Key, Point3<f64>>,
}

/// A voxel's place in the map's order ([`CloudMap::points`]): its brick of
/// `BRICK`³ voxels, the bricks in lexicographic order, then the voxel's Morton index within
/// the brick. Consecutive points of the map lie close together (a run of 16 spans about
/// 7 cm of a kitchen's surfaces, against 25–50 cm in lexicographic order), which the robot
/// field's cloud search prunes by.
type Key = ([i64; 3], u16);

/// Voxels per brick edge (a power of two; 8 voxels of 2 cm: 16 cm).
const BRICK: i64 = 8;

/// The map's key of the voxel `cell`.
fn key(cell: [i64; 3]) -> Key {
    let shift = BRICK.trailing_zeros();
    let mut morton = 0u16;
    for bit in 0..shift {
        for (axis, c) in cell.iter().enumerate() {
            morton |= (((c >> bit) & 1) as u16) << (3 * bit as usize + 2 - axis);
        }
    }
    (cell.map(|c| c >> shift), morton)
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

    /// Merges `points` (world frame), keeping those `keep` accepts; non-finite points are
    /// dropped and counted. A run of consecutive points in one voxel (neighbouring pixels of
    /// a frame) is reduced to its best point before the map is looked up, once per run: the
    /// choice is the same as point by point, since the best point of a voxel does not depend
    /// on the order.
    pub fn merge(
        &mut self,
        points: impl IntoIterator<Item = Point3<f64>>,
        keep: impl Fn(&Point3<f64>) -> bool,
    ) -> MergeCounts {
        let mut counts = MergeCounts::default();
        let mut run: Option<([i64; 3], Point3<f64>)> = None;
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
            match &mut run {
                Some((c, best)) if *c == cell => {
                    if better(self.voxel, &p, best, &cell) {
                        *best = p;
                    }
                }
                _ => {
                    if let Some((c, best)) = run.replace((cell, p)) {
                        counts.new_cells += usize::from(self.place(c, best));
                    }
                }
            }
        }
        if let Some((c, best)) = run {
            counts.new_cells += usize::from(self.place(c, best));
        }
        counts
    }

    /// Puts `p` in the voxel `cell` if it is empty or `p` is better than its point: whether
    /// the voxel was new.
    fn place(&mut self, cell: [i64; 3], p: Point3<f64>) -> bool {
        use std::collections::btree_map::Entry;
        match self.cells.entry(key(cell)) {
            Entry::Vacant(e) => {
                e.insert(p);
                true
            }
            Entry::Occupied(mut e) => {
                if better(self.voxel, &p, e.get(), &cell) {
                    e.insert(p);
                }
                false
            }
        }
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

    /// The points, in the map's voxel order (deterministic): 16 cm bricks in lexicographic
    /// order, each brick's voxels in Morton order, so consecutive points lie close together.
    pub fn points(&self) -> Vec<Point3<f64>> {
        self.cells.values().copied().collect()
    }

    /// A k-d tree over the points, for nearest-point queries; `None` for an empty map.
    pub fn tree(&self) -> Option<NearestPoints> {
        NearestPoints::new(self.points())
    }
}

/// Whether `p` is a better point of the voxel `cell` (edge `voxel`) than `kept`: nearer its
/// centre, ties going to the lexicographically smaller point (so order never matters).
fn better(voxel: f64, p: &Point3<f64>, kept: &Point3<f64>, cell: &[i64; 3]) -> bool {
    let centre = cell.map(|i| (i as f64 + 0.5) * voxel);
    let centre = Point3::new(centre[0], centre[1], centre[2]);
    let (new, old) = ((p - centre).norm_squared(), (kept - centre).norm_squared());
    new < old || (new == old && lexically_less(p, kept))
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
