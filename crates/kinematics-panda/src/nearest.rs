//! "Nearest point first" (the paper's Fig. 13): instead of the robot distance field at every
//! scene point, a k-d tree (`kiddo`) finds the scene point nearest (Euclidean) to the robot's
//! surface and the field is evaluated there only.
//!
//! The robot's surface is represented by seeded samples on every link mesh (link frame, moved
//! with the forward kinematics). The chosen point is the cloud point nearest to any sample;
//! the distance is the learned field at that point. This is an approximation of
//! `min_points Γ_R`: where the learned field's minimum sits on another point (a point nearer
//! to an unsampled part of the surface, or a field error that reorders two close points) it
//! reports a larger distance. [`NearestFirstDistance::exactness`] measures how often and by
//! how much against the exact search.

use fields::{ConfigDistanceField, Matrix, Vector};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::PandaError;
use crate::geometry::RobotMeshes;
use crate::rdf::{RobotSdf, surface_samples};
use crate::robot::{ARM_JOINTS, LinkId, Panda, Poses};

/// A scene point cloud in a k-d tree with the robot's surface samples.
pub struct NearestFirstCloud {
    tree: ImmutableKdTree<f64, 3>,
    points: Vec<Point3<f64>>,
    samples: Vec<(LinkId, Point3<f64>)>,
}

impl std::fmt::Debug for NearestFirstCloud {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NearestFirstCloud")
            .field("points", &self.points.len())
            .field("samples", &self.samples.len())
            .finish()
    }
}

impl NearestFirstCloud {
    /// Builds the tree over `points` and draws `samples_per_link` seeded surface samples on
    /// every link mesh. Fails for an empty cloud, a non-finite point or no samples.
    pub fn new(
        meshes: &RobotMeshes,
        points: Vec<Point3<f64>>,
        samples_per_link: usize,
        seed: u64,
    ) -> Result<Self, PandaError> {
        if points.is_empty() {
            return Err(PandaError::EmptyCloud);
        }
        if let Some(index) = points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(PandaError::NonFinitePoint { index });
        }
        if samples_per_link == 0 {
            return Err(PandaError::Description(
                "nearest-point-first needs at least one surface sample per link".into(),
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut samples = Vec::with_capacity(meshes.links().len() * samples_per_link);
        for mesh in meshes.links() {
            for (p, _) in surface_samples(mesh, samples_per_link, &mut rng) {
                samples.push((mesh.link, p));
            }
        }
        let coords: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
        Ok(Self {
            tree: ImmutableKdTree::new_from_slice(&coords),
            points,
            samples,
        })
    }

    /// Adds surface samples of something rigid on `link` (a held object), in the link's
    /// frame, so the point nearest to it can be chosen too; a non-finite sample is refused.
    pub fn add_samples(
        &mut self,
        link: LinkId,
        samples: impl IntoIterator<Item = Point3<f64>>,
    ) -> Result<(), PandaError> {
        let start = self.samples.len();
        self.samples.extend(samples.into_iter().map(|p| (link, p)));
        if self.samples[start..]
            .iter()
            .any(|(_, p)| p.iter().any(|v| !v.is_finite()))
        {
            self.samples.truncate(start);
            return Err(PandaError::Description(
                "a surface sample of nearest point first is not finite".into(),
            ));
        }
        Ok(())
    }

    /// Drops the surface samples of the links `fixed` (those that never move, as
    /// [`RobotSdf::without_links`](crate::RobotSdf::without_links) drops their fields); the
    /// other links' samples stay as drawn. An error if no sample would remain, as for
    /// [`NearestFirstCloud::new`].
    pub fn without_links(mut self, fixed: &[LinkId]) -> Result<Self, PandaError> {
        self.samples.retain(|(link, _)| !fixed.contains(link));
        if self.samples.is_empty() {
            return Err(PandaError::Description(
                "nearest-point-first has no surface sample left on a moving link".into(),
            ));
        }
        Ok(self)
    }

    /// The scene points.
    pub fn points(&self) -> &[Point3<f64>] {
        &self.points
    }

    /// The robot surface samples (link, point in link coordinates).
    pub fn samples(&self) -> &[(LinkId, Point3<f64>)] {
        &self.samples
    }

    /// The index of the scene point nearest to any surface sample at `poses`, and that
    /// Euclidean distance (allocation-free).
    pub fn nearest(&self, poses: &Poses) -> (usize, f64) {
        let mut best = (0usize, f64::INFINITY);
        for (link, p) in &self.samples {
            let x = poses.get(*link).transform_point(p);
            let n = self.tree.nearest_one::<SquaredEuclidean>(&[x.x, x.y, x.z]);
            if n.distance < best.1 {
                best = (n.item as usize, n.distance);
            }
        }
        (best.0, best.1.sqrt())
    }
}

/// The robot against a scene cloud, nearest point first, as a configuration-space distance
/// (`fields::ConfigDistanceField<7>`): `Γ(q) = Γ_R(x*, q)` with `x*` the cloud point nearest to
/// the robot's surface samples; gradient and Hessian those of the field at `x*` (attached
/// objects count in `Γ_R` but carry no surface samples).
#[derive(Debug, Clone, Copy)]
pub struct NearestFirstDistance<'a> {
    /// The robot.
    pub panda: &'a Panda,
    /// Its distance field.
    pub rdf: &'a RobotSdf,
    /// The scene cloud with its tree.
    pub cloud: &'a NearestFirstCloud,
}

/// How the nearest-point-first distance compares with the exact minimum over the cloud.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exactness {
    /// Configurations compared.
    pub configurations: usize,
    /// Configurations where the chosen point is not the exact search's.
    pub other_point: usize,
    /// Largest `Γ_nearest − Γ_exact` (≥ 0: the approximation never reports less).
    pub max_excess: f64,
}

impl NearestFirstDistance<'_> {
    /// The chosen scene point's index at `q`.
    pub fn chosen(&self, q: &Vector<ARM_JOINTS>) -> usize {
        self.cloud.nearest(&self.panda.forward_kinematics(q)).0
    }

    /// Compares with the exact search ([`RobotSdf::cloud_query`]) at each of `configurations`
    /// (one forward kinematics, one tree search and one exact search per configuration).
    pub fn exactness(&self, configurations: &[Vector<ARM_JOINTS>]) -> Exactness {
        let mut out = Exactness {
            configurations: configurations.len(),
            other_point: 0,
            max_excess: 0.0,
        };
        for q in configurations {
            let poses = self.panda.forward_kinematics(q);
            let mine = self.cloud.nearest(&poses).0;
            let Some((theirs, exact)) =
                self.rdf.cloud_query(self.panda, &poses, &self.cloud.points)
            else {
                continue;
            };
            if theirs != mine {
                out.other_point += 1;
            }
            let chosen = self
                .rdf
                .query(self.panda, &poses, &self.cloud.points[mine])
                .distance;
            out.max_excess = out.max_excess.max(chosen - exact.distance);
        }
        out
    }
}

impl ConfigDistanceField<ARM_JOINTS> for NearestFirstDistance<'_> {
    fn distance_grad_hess_q(
        &self,
        q: &Vector<ARM_JOINTS>,
    ) -> (f64, Vector<ARM_JOINTS>, Matrix<ARM_JOINTS>) {
        let poses = self.panda.forward_kinematics(q);
        let (k, _) = self.cloud.nearest(&poses);
        let jet = self
            .rdf
            .query_with_hessian(self.panda, &poses, &self.cloud.points[k]);
        (jet.query.distance, jet.query.grad_q, jet.hess_q)
    }

    fn distance_and_grad_q(&self, q: &Vector<ARM_JOINTS>) -> (f64, Vector<ARM_JOINTS>) {
        let poses = self.panda.forward_kinematics(q);
        let (k, _) = self.cloud.nearest(&poses);
        let r = self.rdf.query(self.panda, &poses, &self.cloud.points[k]);
        (r.distance, r.grad_q)
    }
}
