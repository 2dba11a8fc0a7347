//! The data of the field: touching prefixes of every piece at the nodes of an `(r, z)` grid,
//! for points on the `+x` half of the base's `xz` plane (angle 0 about joint 1's axis).

use std::sync::atomic::{AtomicUsize, Ordering};

use fields::Vector;
use kinematics_panda::{ARM_JOINTS, IkConfig, Panda, RobotHulls};
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::error::CdfError;
use crate::touch::{
    Contact, contacts, piece_distance, piece_links, prefix_length, project_to_touching,
};

/// How the data are made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CdfConfig {
    /// The grid's range of distances from joint 1's axis (m).
    pub r: [f64; 2],
    /// The grid's range of heights above the base (m).
    pub z: [f64; 2],
    /// Node spacing in `r` and `z` (m).
    pub spacing: f64,
    /// Seeded starts projected per node and piece.
    pub starts: usize,
    /// Seed of the starts; node `k` draws from its own stream.
    pub seed: u64,
    /// A configuration touches the point when its distance is at most this (m).
    pub tolerance: f64,
    /// Newton steps allowed per start.
    pub iterations: usize,
    /// Largest change of the configuration per step (rad).
    pub max_step: f64,
}

impl Default for CdfConfig {
    /// The Panda's reach and more (it touches nothing beyond 1.2 m from its axis or outside
    /// −0.4 to 1.4 m in height), 5 cm nodes, 32 starts.
    fn default() -> Self {
        Self {
            r: [0.0, 1.2],
            z: [-0.4, 1.4],
            spacing: 0.05,
            starts: 32,
            seed: 23,
            tolerance: 1e-4,
            iterations: 40,
            max_step: 0.3,
        }
    }
}

/// The nodes `(r0 + i·spacing, z0 + j·spacing)`, `i < nr`, `j < nz`, stored `j`-major
/// (`node = j · nr + i`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// First `r` (m).
    pub r0: f64,
    /// First `z` (m).
    pub z0: f64,
    /// Spacing (m).
    pub spacing: f64,
    /// Nodes along `r`.
    pub nr: usize,
    /// Nodes along `z`.
    pub nz: usize,
}

impl Grid {
    /// The grid of `config`, checked with the rest of its settings.
    pub fn new(config: &CdfConfig) -> Result<Self, CdfError> {
        let ok = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let count = |[lo, hi]: [f64; 2]| ((hi - lo) / config.spacing).round() as usize + 1;
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let valid = ok(&config.r)
            && ok(&config.z)
            && positive(config.spacing)
            && config.r[0] >= 0.0
            && config.r[1] > config.r[0]
            && config.z[1] > config.z[0]
            && positive(config.tolerance)
            && positive(config.max_step)
            && config.starts > 0;
        if !valid {
            return Err(CdfError::Config(format!("{config:?}")));
        }
        Ok(Self {
            r0: config.r[0],
            z0: config.z[0],
            spacing: config.spacing,
            nr: count(config.r).max(2),
            nz: count(config.z).max(2),
        })
    }

    /// How many nodes there are.
    pub fn len(&self) -> usize {
        self.nr * self.nz
    }

    /// Whether there are none (never: a grid has at least 2 × 2 nodes).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Node `k`'s point: `(r, 0, z)` in the base frame.
    pub fn point(&self, k: usize) -> Point3<f64> {
        let (i, j) = (k % self.nr, k / self.nr);
        Point3::new(
            self.r0 + i as f64 * self.spacing,
            0.0,
            self.z0 + j as f64 * self.spacing,
        )
    }
}

/// The touching prefixes of one piece at one node, flat (`joints` values each).
#[derive(Debug, Clone, PartialEq)]
pub struct ContactSet {
    /// The prefix length.
    pub joints: usize,
    /// The prefixes, one after the other.
    pub prefixes: Vec<f64>,
    /// At each prefix, the touching set's unit normal in the prefix's joints (the direction
    /// in which the piece moves away from the point: `∇_q d / |∇_q d|`), laid out the same.
    pub normals: Vec<f64>,
}

impl ContactSet {
    /// How many prefixes are stored.
    pub fn len(&self) -> usize {
        self.prefixes.len() / self.joints.max(1)
    }

    /// Whether none are.
    pub fn is_empty(&self) -> bool {
        self.prefixes.is_empty()
    }

    /// Prefix `k`.
    pub fn prefix(&self, k: usize) -> &[f64] {
        &self.prefixes[k * self.joints..(k + 1) * self.joints]
    }

    /// The normal at prefix `k`.
    pub fn normal(&self, k: usize) -> &[f64] {
        &self.normals[k * self.joints..(k + 1) * self.joints]
    }
}

/// Touching prefixes of every piece at every node of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct CdfData {
    /// How they were made.
    pub config: CdfConfig,
    /// The grid.
    pub grid: Grid,
    /// The robot's pieces that can touch a point.
    pub contacts: Vec<Contact>,
    /// The joint limits the prefixes keep.
    pub limits: [[f64; 2]; ARM_JOINTS],
    /// Per node, per contact (in `contacts` order), its touching prefixes.
    pub nodes: Vec<Vec<ContactSet>>,
}

impl CdfData {
    /// Projects `config.starts` seeded starts per node and piece onto the piece's touching
    /// set ([`project_to_touching`]), keeping those that get there with no piece the prefix
    /// alone moves (the base among them) holding the point inside. Nodes run in parallel;
    /// each node and piece draws from its own random stream, so the data do not depend on the
    /// number of threads, and one piece's set does not depend on the others.
    /// `progress(done, total)` counts nodes.
    pub fn generate(
        panda: &Panda,
        hulls: &RobotHulls,
        config: &CdfConfig,
        progress: impl Fn(usize, usize) + Sync,
    ) -> Result<Self, CdfError> {
        let grid = Grid::new(config)?;
        let contacts = contacts(panda, hulls);
        let maker = Maker::new(panda, hulls, config);
        let done = AtomicUsize::new(0);
        let nodes = (0..grid.len())
            .into_par_iter()
            .map(|k| {
                let sets = (0..contacts.len())
                    .map(|j| maker.set(&grid, k, j, &contacts[j]))
                    .collect();
                progress(done.fetch_add(1, Ordering::Relaxed) + 1, grid.len());
                sets
            })
            .collect();
        Ok(Self {
            config: *config,
            grid,
            contacts,
            limits: *panda.limits(),
            nodes,
        })
    }

    /// The data of the robot holding more objects: `hulls` must have these data's pieces
    /// first, in order (it holds what they held, and more). Only the new pieces' sets are
    /// made; the others are kept, less the configurations at which a new piece moved by
    /// their prefix holds the point inside. The result is what [`CdfData::generate`] makes
    /// for `hulls`, for about the cost of the new pieces alone.
    pub fn holding(
        &self,
        panda: &Panda,
        hulls: &RobotHulls,
        progress: impl Fn(usize, usize) + Sync,
    ) -> Result<Self, CdfError> {
        let contacts = contacts(panda, hulls);
        let old = self.contacts.len();
        if contacts.len() < old
            || contacts[..old] != self.contacts[..]
            || self.limits != *panda.limits()
        {
            return Err(CdfError::Mismatch(
                "the robot does not carry these data's pieces first".into(),
            ));
        }
        let maker = Maker::new(panda, hulls, &self.config);
        let done = AtomicUsize::new(0);
        let nodes = self
            .nodes
            .par_iter()
            .enumerate()
            .map(|(k, kept)| {
                let p = self.grid.point(k);
                let sets = (0..contacts.len())
                    .map(|j| match kept.get(j) {
                        Some(set) => maker.still_on_the_boundary(set, &contacts[j], &p),
                        None => maker.set(&self.grid, k, j, &contacts[j]),
                    })
                    .collect();
                progress(done.fetch_add(1, Ordering::Relaxed) + 1, self.grid.len());
                sets
            })
            .collect();
        Ok(Self {
            contacts,
            nodes,
            ..self.clone()
        })
    }

    /// How many touching prefixes are stored in all.
    pub fn stored(&self) -> usize {
        self.nodes.iter().flatten().map(ContactSet::len).sum()
    }
}

/// What making the sets needs: the robot, its pieces' prefix lengths and the settings.
struct Maker<'a> {
    panda: &'a Panda,
    hulls: &'a RobotHulls,
    config: &'a CdfConfig,
    rest: Vector<ARM_JOINTS>,
    /// Every piece's prefix length, the base's 0 among them.
    moved_by: Vec<usize>,
}

impl<'a> Maker<'a> {
    fn new(panda: &'a Panda, hulls: &'a RobotHulls, config: &'a CdfConfig) -> Self {
        let moved_by = piece_links(hulls)
            .map(|l| prefix_length(panda, l))
            .collect();
        Self {
            panda,
            hulls,
            config,
            rest: Vector::<ARM_JOINTS>::from_column_slice(&IkConfig::default().rest),
            moved_by,
        }
    }

    /// Whether no piece that `c`'s prefix alone moves holds `p` inside at `q`: a prefix at
    /// which one does touches nothing from outside, whatever the other joints do.
    fn on_the_boundary(&self, q: &Vector<ARM_JOINTS>, c: &Contact, p: &Point3<f64>) -> bool {
        let poses = self.panda.forward_kinematics(q);
        self.moved_by.iter().enumerate().all(|(i, joints)| {
            *joints > c.joints
                || self
                    .hulls
                    .piece_point_distance(i, &self.hulls.piece_pose(i, &poses), p)
                    .0
                    >= -self.config.tolerance
        })
    }

    /// The set of piece `j` (`c`) at node `k`, from its own stream of starts.
    fn set(&self, grid: &Grid, k: usize, j: usize, c: &Contact) -> ContactSet {
        let config = self.config;
        let limits = self.panda.limits();
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        rng.set_stream((k * 64 + j) as u64);
        let p = grid.point(k);
        let mut prefixes = Vec::new();
        let mut normals = Vec::new();
        for _ in 0..config.starts {
            let mut q0 = self.rest;
            for i in 0..c.joints {
                let [lo, hi] = limits[i];
                q0[i] = rng.random_range(lo + 0.05..hi - 0.05);
            }
            if let Some(q) = project_to_touching(
                self.panda,
                self.hulls,
                c,
                &p,
                &q0,
                config.tolerance,
                config.iterations,
                config.max_step,
            ) && self.on_the_boundary(&q, c, &p)
                && let (_, Some(g)) = piece_distance(
                    self.panda,
                    self.hulls,
                    &self.panda.forward_kinematics(&q),
                    c,
                    &p,
                )
                && g.norm() > 1e-9
            {
                prefixes.extend(q.iter().take(c.joints));
                normals.extend((g / g.norm()).iter().take(c.joints));
            }
        }
        ContactSet {
            joints: c.joints,
            prefixes,
            normals,
        }
    }

    /// `set` (of piece `c` at `p`) less the prefixes no longer on the boundary.
    fn still_on_the_boundary(&self, set: &ContactSet, c: &Contact, p: &Point3<f64>) -> ContactSet {
        let mut kept = ContactSet {
            joints: set.joints,
            prefixes: Vec::new(),
            normals: Vec::new(),
        };
        for s in 0..set.len() {
            let mut q = self.rest;
            for (i, v) in set.prefix(s).iter().enumerate() {
                q[i] = *v;
            }
            if self.on_the_boundary(&q, c, p) {
                kept.prefixes.extend_from_slice(set.prefix(s));
                kept.normals.extend_from_slice(set.normal(s));
            }
        }
        kept
    }
}
