//! The robot distance field (docs/method.md §2, (15)): one 3-D Bernstein SDF per link, fitted in the
//! link frame to the exact mesh distance, composed as `Γ_R(x, q) = min_k Γ_k(link_from_base(q) x)`
//! with analytic gradients with respect to the point and the joints.

use std::sync::Arc;

use fields::{ConfigDistanceField, DistanceField, DistanceFieldHessian, Matrix, Vector};
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sdf_bp::{BernsteinSdf, FitConfig, FitStats};

use crate::error::PandaError;
use crate::geometry::{LinkMesh, RobotMeshes};
use crate::robot::{ARM_JOINTS, LinkId, Panda, Pose, Poses};

mod fit;
pub use fit::*;

mod work;
pub use work::*;

mod far;

mod bound;
use bound::{Bound, Sphere};

mod cloud;
pub use cloud::{CLOUD_BLOCK, CloudRuns};

/// How each link's field is fitted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RdfConfig {
    /// Bernstein basis functions per axis (paper: 14).
    pub n: usize,
    /// The fitting box is the link mesh's bounding box grown by this much on every side (m).
    pub margin: f64,
    /// Samples near the surface: surface points (area-weighted) moved along the normal by a
    /// Gaussian offset of standard deviation `near_sigma`.
    pub near_samples: usize,
    /// Standard deviation of the near-surface offset (m).
    pub near_sigma: f64,
    /// Samples uniform in the box.
    pub uniform_samples: usize,
    /// Extra weight of samples at the surface (sdf-bp's `α`).
    pub surface_weight: f64,
    /// Width of that weighting (m).
    pub surface_band: f64,
    /// Seed of the sampling.
    pub seed: u64,
}

impl Default for RdfConfig {
    /// `n = 14`, 3 cm margin, 24 000 near samples (σ = 1 cm), 8 000 uniform, surface weight 10
    /// within 5 mm, seed 0.
    fn default() -> Self {
        Self {
            n: 14,
            margin: 0.03,
            near_samples: 24_000,
            near_sigma: 0.01,
            uniform_samples: 8_000,
            surface_weight: 10.0,
            surface_band: 0.005,
            seed: 0,
        }
    }
}

/// One link's fitted field (link coordinates).
#[derive(Debug, Clone, PartialEq)]
pub struct LinkSdf {
    /// The link.
    pub link: LinkId,
    /// The field.
    pub field: BernsteinSdf<3>,
}

/// What fitting one link did.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkFit {
    /// The link.
    pub link: LinkId,
    /// Solver statistics.
    pub stats: FitStats,
    /// Samples used.
    pub samples: usize,
}

/// The domain of the robot field's queries: points within this distance (m) of the base
/// (the Panda reaches 0.855 m). Beyond it the fitted fields would be evaluated far outside
/// their boxes, where squares overflow or lose every digit, so [`RobotSdf::query`] answers a
/// finite point there with a rigorous lower bound instead, the nearest of the parts' bounding
/// balls, with that bound's exact derivatives (finite for every finite point); a non-finite
/// point gets `Γ = +∞` and zero gradients. `panda-query` refuses points beyond the range.
pub const QUERY_RANGE: f64 = 100.0;

/// The robot distance field: one Bernstein field per link with a collision mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSdf {
    links: Vec<LinkSdf>,
    bounds: Vec<Bound>,
    attached: Vec<Attached>,
}

/// An object rigidly attached to a link (a grasped plate, a tool) with its own distance field
/// in the object's frame; it counts as part of the robot in every query.
#[derive(Clone)]
pub struct Attached {
    /// Name for reports.
    pub name: String,
    /// The carrying link (e.g. `panda_hand`).
    pub link: LinkId,
    /// `link_from_object`.
    pub link_from_object: Pose,
    /// The radius (m) of a ball about the object's origin that contains the object. The field
    /// must be at least `‖y‖ − radius` at every `y` (true of the exact signed distance of an
    /// object inside the ball): the far answer beyond [`QUERY_RANGE`] bounds the object's
    /// distance by it.
    pub radius: f64,
    /// The object's distance field (object frame). It must be 1-Lipschitz, as an exact signed
    /// distance is: the cloud search bounds it over a ball of points from its value at the
    /// ball's centre.
    pub field: Arc<dyn DistanceFieldHessian<3> + Send + Sync>,
}

impl Attached {
    /// The object alone at `x` (its exact field, not the minimum with the links) with `∇_x`,
    /// `∇_q` and `∇²_q` as [`RobotSdf::query_with_hessian`] gives them (its `link` the
    /// carrier, `attached` unset); `None` at a non-finite `x`.
    pub fn jet(&self, panda: &Panda, poses: &Poses, x: &Point3<f64>) -> Option<RdfJet> {
        if !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        let frame = poses.get(self.link) * self.link_from_object;
        let y = frame.inverse_transform_point(x);
        let (distance, g_y, h_y) = self.field.distance_gradient_hessian(&y.coords);
        let grad_x = frame.rotation * g_y;
        let grad_q = joint_gradient(panda, poses, x, &grad_x, self.link);
        Some(RdfJet {
            query: RdfQuery {
                distance,
                link: self.link,
                attached: None,
                grad_x,
                grad_q,
            },
            hess_q: joint_hessian(panda, poses, x, &frame, self.link, &g_y, &h_y),
        })
    }
}

impl std::fmt::Debug for Attached {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Attached")
            .field("name", &self.name)
            .field("link", &self.link)
            .field("link_from_object", &self.link_from_object)
            .field("radius", &self.radius)
            .finish_non_exhaustive()
    }
}

impl PartialEq for Attached {
    /// Same name, link and pose, and the very same field.
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
            && self.link == other.link
            && self.link_from_object == other.link_from_object
            && self.radius == other.radius
            && Arc::ptr_eq(&self.field, &other.field)
    }
}

/// Where a query point lies with respect to [`QUERY_RANGE`].
enum Reach {
    Within,
    Far,
    NonFinite,
}

fn reach(x: &Point3<f64>) -> Reach {
    if !x.coords.iter().all(|c| c.is_finite()) {
        Reach::NonFinite
    } else if x.coords.norm_squared() <= QUERY_RANGE * QUERY_RANGE {
        Reach::Within
    } else {
        Reach::Far
    }
}

/// The field at one point for one configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RdfQuery {
    /// `Γ_R(x, q)` (m).
    pub distance: f64,
    /// The link that attains the minimum (the carrying link for an attached object).
    pub link: LinkId,
    /// The attached object that attains it, if one does (index into [`RobotSdf::attached`]).
    pub attached: Option<usize>,
    /// `∇_x Γ_R` (base frame).
    pub grad_x: Vector3<f64>,
    /// `∇_q Γ_R` (per rad).
    pub grad_q: Vector<ARM_JOINTS>,
}

impl RobotSdf {
    /// Fits every link of `meshes`; `progress(done, total)` after each link.
    pub fn fit(
        meshes: &RobotMeshes,
        config: &RdfConfig,
        mut progress: impl FnMut(usize, usize),
    ) -> Result<(Self, Vec<LinkFit>), PandaError> {
        let total = meshes.links().len();
        let mut links = Vec::with_capacity(total);
        let mut fits = Vec::with_capacity(total);
        for (k, m) in meshes.links().iter().enumerate() {
            let (l, f) = fit_link(m, config)?;
            links.push(l);
            fits.push(f);
            progress(k + 1, total);
        }
        Ok((Self::with_bounds(links), fits))
    }

    /// A field from already fitted links (e.g. loaded from a model file).
    pub fn from_links(links: Vec<LinkSdf>) -> Result<Self, PandaError> {
        if links.is_empty() {
            return Err(no_links());
        }
        Ok(Self::with_bounds(links))
    }

    fn with_bounds(links: Vec<LinkSdf>) -> Self {
        let bounds = links.iter().map(|l| Bound::of(&l.field)).collect();
        Self {
            links,
            bounds,
            attached: Vec::new(),
        }
    }

    /// Attaches an object (it moves with its link and is part of every query from now on).
    /// Its bounding radius must be finite and not negative.
    pub fn attach(&mut self, object: Attached) -> Result<(), PandaError> {
        if !(object.radius.is_finite() && object.radius >= 0.0) {
            return Err(PandaError::Fit(format!(
                "attached object '{}': bounding radius {} is not a finite length",
                object.name, object.radius
            )));
        }
        self.attached.push(object);
        Ok(())
    }

    /// This field without the links `fixed` (and their bounds), its attached objects kept:
    /// the field an avoidance in configuration space asks. A link that never moves (the base,
    /// `panda_link0`) has `∇_q Γ = 0` at every point, so a scene point nearest to it (the
    /// pedestal the robot stands on) would stand for the whole cloud with a gradient no motion
    /// can follow, and hide every obstacle farther than it. An error if no link would remain.
    pub fn without_links(&self, fixed: &[LinkId]) -> Result<Self, PandaError> {
        // The kept links keep their bounds: each is its own field's, and computing it again
        // is most of the cost of a load.
        let (links, bounds): (Vec<LinkSdf>, Vec<Bound>) = self
            .links
            .iter()
            .zip(&self.bounds)
            .filter(|(l, _)| !fixed.contains(&l.link))
            .map(|(l, b)| (l.clone(), b.clone()))
            .unzip();
        if links.is_empty() {
            return Err(no_links());
        }
        Ok(Self {
            links,
            bounds,
            attached: self.attached.clone(),
        })
    }

    /// The attached objects.
    pub fn attached(&self) -> &[Attached] {
        &self.attached
    }

    /// The per-link fields.
    pub fn links(&self) -> &[LinkSdf] {
        &self.links
    }

    /// `Γ_k` of one link at a base-frame point, with `∇_x` in the base frame.
    pub fn link_distance(
        &self,
        poses: &Poses,
        link: &LinkSdf,
        x: &Point3<f64>,
    ) -> (f64, Vector3<f64>) {
        let pose = poses.get(link.link);
        let y = pose.inverse_transform_point(x);
        let (v, g) = link.field.distance_and_gradient(&y.coords);
        (v, pose.rotation * g)
    }

    /// The links whose rigorous bound at `x` is below `cutoff` (sphere first where given),
    /// as `(bound, index)` in the order of their bounds, and how many there are.
    fn links_below<T: Tally>(
        &self,
        poses: &Poses,
        x: &Point3<f64>,
        cutoff: f64,
        spheres: Option<&[Sphere]>,
        tally: &mut T,
    ) -> ([(f64, usize); crate::robot::MAX_LINKS], usize) {
        let mut order = [(0.0f64, 0usize); crate::robot::MAX_LINKS];
        let mut n = 0;
        for k in 0..self.links.len() {
            if let Some(s) = spheres {
                tally.spheres(1);
                if s[k].at(x) >= cutoff {
                    continue;
                }
            }
            let lb = self.link_bound(poses, k, x);
            tally.bounds(1);
            if lb < cutoff {
                order[n] = (lb, k);
                n += 1;
            }
        }
        order[..n].sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        (order, n)
    }

    /// The closest link to `x` if its distance is below `cutoff`: `(Γ, ∇_xΓ, link)`. Links are
    /// visited in the order of their lower bounds and skipped once the bound reaches the best
    /// value so far (exact: the bounds are rigorous). `tally` hears of every bound and field
    /// evaluated (`()` for none).
    fn closest_link<T: Tally>(
        &self,
        poses: &Poses,
        x: &Point3<f64>,
        cutoff: f64,
        spheres: Option<&[Sphere]>,
        tally: &mut T,
    ) -> Option<(f64, Vector3<f64>, LinkId, Option<usize>)> {
        let (order, n) = self.links_below(poses, x, cutoff, spheres, tally);
        let mut best: Option<(f64, Vector3<f64>, LinkId, Option<usize>)> = None;
        let mut bound = cutoff;
        // Attached objects first (no bound is known for an arbitrary field).
        for (k, a) in self.attached.iter().enumerate() {
            let frame = poses.get(a.link) * a.link_from_object;
            let y = frame.inverse_transform_point(x);
            let (v, g) = a.field.distance_and_gradient(&y.coords);
            tally.attached();
            if v < bound {
                bound = v;
                best = Some((v, frame.rotation * g, a.link, Some(k)));
            }
        }
        for &(lb, k) in &order[..n] {
            if lb >= bound {
                break;
            }
            let l = &self.links[k];
            let (v, g) = self.link_distance(poses, l, x);
            tally.link(k);
            if v < bound {
                bound = v;
                best = Some((v, g, l.link, None));
            }
        }
        best
    }

    /// `Γ_R(x, q)` at the configuration whose `poses` are given, with `∇_x` and the analytic
    /// `∇_q`: for the closest link `k`, `∂Γ/∂q_i = −∇_xΓ · (z_i × (x − o_i))` for every joint
    /// `i` that moves `k` (the point seen from the link moves opposite to the link). Beyond
    /// [`QUERY_RANGE`]: the far lower bound (see there); at a non-finite `x`: `Γ = +∞`, zero
    /// gradients, the first link.
    pub fn query(&self, panda: &Panda, poses: &Poses, x: &Point3<f64>) -> RdfQuery {
        self.query_with(panda, poses, x, &mut ())
    }

    /// Whether `Γ_R(x, q) ≤ d` at the configuration of `poses`: the answer of
    /// `self.query(panda, poses, x).distance <= d`, found without the minimum. The attached
    /// objects are asked first, then only the links whose rigorous bound is at most `d` (in the
    /// order of their bounds), stopping at the first piece within `d`. This is the robot
    /// filter's question, and most points near the robot need no link evaluated at all.
    pub fn within(&self, panda: &Panda, poses: &Poses, x: &Point3<f64>, d: f64) -> bool {
        match reach(x) {
            Reach::NonFinite => return f64::INFINITY <= d,
            Reach::Far => return self.far(panda, poses, x).query.distance <= d,
            Reach::Within => {}
        }
        for a in &self.attached {
            let frame = poses.get(a.link) * a.link_from_object;
            let y = frame.inverse_transform_point(x);
            if a.field.distance(&y.coords) <= d {
                return true;
            }
        }
        // A bound at most `d` is one below the next number up.
        let (order, n) = self.links_below(poses, x, d.next_up(), None, &mut ());
        order[..n].iter().any(|&(_, k)| {
            let l = &self.links[k];
            let y = poses.get(l.link).inverse_transform_point(x);
            l.field.distance(&y.coords) <= d
        })
    }

    /// [`RobotSdf::query`], telling `tally` what it evaluates.
    fn query_with<T: Tally>(
        &self,
        panda: &Panda,
        poses: &Poses,
        x: &Point3<f64>,
        tally: &mut T,
    ) -> RdfQuery {
        let far = RdfQuery {
            distance: f64::INFINITY,
            link: self.links[0].link,
            attached: None,
            grad_x: Vector3::zeros(),
            grad_q: Vector::<ARM_JOINTS>::zeros(),
        };
        match reach(x) {
            Reach::NonFinite => return far,
            Reach::Far => return self.far(panda, poses, x).query,
            Reach::Within => {}
        }
        // Within the range every bound is finite, so the unbounded search finds a link.
        let Some((distance, grad_x, link, attached)) =
            self.closest_link(poses, x, f64::INFINITY, None, tally)
        else {
            return far;
        };
        let grad_q = joint_gradient(panda, poses, x, &grad_x, link);
        for i in 0..ARM_JOINTS {
            if panda.moves(i, link) {
                tally.joint();
            }
        }
        RdfQuery {
            distance,
            link,
            attached,
            grad_x,
            grad_q,
        }
    }
}

/// The error of a robot field without links.
fn no_links() -> PandaError {
    PandaError::Fit("a robot field needs at least one link".into())
}

/// `∇_q Γ` of a piece carried by `carrier` whose field at `x` has the world gradient `grad_x`:
/// `∂Γ/∂q_i = −∇_xΓ · (z_i × (x − o_i))` for the joints `i` that move it (the point seen from
/// the piece moves opposite to it), 0 for the others.
fn joint_gradient(
    panda: &Panda,
    poses: &Poses,
    x: &Point3<f64>,
    grad_x: &Vector3<f64>,
    carrier: LinkId,
) -> Vector<ARM_JOINTS> {
    Vector::<ARM_JOINTS>::from_fn(|i, _| {
        if panda.moves(i, carrier) {
            -grad_x.dot(&poses.joint_axis(i).cross(&(x - poses.joint_anchor(i))))
        } else {
            0.0
        }
    })
}

/// `∇²_q Γ` of a piece carried by `carrier` whose field at `x` (seen in `frame`) has the
/// gradient `g_y` and Hessian `h_y` in the piece's coordinates (the formula of
/// [`RobotSdf::query_with_hessian`]), symmetrised.
fn joint_hessian(
    panda: &Panda,
    poses: &Poses,
    x: &Point3<f64>,
    frame: &nalgebra::Isometry3<f64>,
    carrier: LinkId,
    g_y: &Vector3<f64>,
    h_y: &nalgebra::Matrix3<f64>,
) -> Matrix<ARM_JOINTS> {
    let rt = frame.rotation.inverse();
    let moved: [bool; ARM_JOINTS] = std::array::from_fn(|i| panda.moves(i, carrier));
    let z: [Vector3<f64>; ARM_JOINTS] = std::array::from_fn(|i| poses.joint_axis(i));
    let o: [Point3<f64>; ARM_JOINTS] = std::array::from_fn(|i| poses.joint_anchor(i));
    let w: [Vector3<f64>; ARM_JOINTS] = std::array::from_fn(|i| z[i].cross(&(x - o[i])));
    // Columns of A = ∂y/∂q (link coordinates).
    let a: [Vector3<f64>; ARM_JOINTS] = std::array::from_fn(|i| {
        if moved[i] {
            -(rt * w[i])
        } else {
            Vector3::zeros()
        }
    });
    let mut hess_q = Matrix::<ARM_JOINTS>::zeros();
    for i in 0..ARM_JOINTS {
        for j in 0..ARM_JOINTS {
            if !(moved[i] && moved[j]) {
                continue;
            }
            let dw = if j < i {
                z[j].cross(&z[i]).cross(&(x - o[i])) - z[i].cross(&z[j].cross(&(o[i] - o[j])))
            } else {
                Vector3::zeros()
            };
            let d2y = rt * (z[j].cross(&w[i]) - dw);
            hess_q[(i, j)] = a[i].dot(&(h_y * a[j])) + g_y.dot(&d2y);
        }
    }
    (hess_q + hess_q.transpose()) * 0.5
}

/// The field at one point with its Hessian with respect to the joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RdfJet {
    /// Value, gradients and closest link.
    pub query: RdfQuery,
    /// `∇²_q Γ_R` (closest link's field; the min over links is not smooth where it switches).
    pub hess_q: Matrix<ARM_JOINTS>,
}

impl RobotSdf {
    /// [`Self::query`] plus `∇²_q Γ_R`, analytic. With `y(q) = link_from_base(q) x` and
    /// `w_i = z_i × (x − o_i)`: `∂y/∂q_i = −Rᵀ w_i`, `∂²y/∂q_i∂q_j = Rᵀ (z_j × w_i − ∂w_i/∂q_j)`
    /// where `∂w_i/∂q_j = (z_j × z_i) × (x − o_i) − z_i × (z_j × (o_i − o_j))` for `j < i` (joint
    /// `j` moves joint `i`'s frame) and 0 otherwise; `∇²_q Γ = Aᵀ ∇²_y Γ A + Σ ∂_y Γ ∂²y`.
    pub fn query_with_hessian(&self, panda: &Panda, poses: &Poses, x: &Point3<f64>) -> RdfJet {
        match reach(x) {
            Reach::Far => return self.far(panda, poses, x),
            Reach::NonFinite | Reach::Within => {}
        }
        let query = self.query(panda, poses, x);
        if query.distance == f64::INFINITY {
            return RdfJet {
                query,
                hess_q: Matrix::<ARM_JOINTS>::zeros(),
            };
        }
        let (frame, (_, g_y, h_y)) = match query.attached {
            Some(k) => {
                let a = &self.attached[k];
                let frame = poses.get(a.link) * a.link_from_object;
                let y = frame.inverse_transform_point(x);
                (frame, a.field.distance_gradient_hessian(&y.coords))
            }
            None => {
                let link = self
                    .links
                    .iter()
                    .find(|l| l.link == query.link)
                    .expect("the closest link is one of ours");
                let frame = *poses.get(link.link);
                let y = frame.inverse_transform_point(x);
                (frame, link.field.distance_gradient_hessian(&y.coords))
            }
        };
        let hess_q = joint_hessian(panda, poses, x, &frame, query.link, &g_y, &h_y);
        RdfJet { query, hess_q }
    }

    /// The attached object `k` alone at `x` ([`Attached::jet`], its `attached` set to `k`);
    /// `None` for no such object or a non-finite `x`.
    pub fn attached_jet(
        &self,
        panda: &Panda,
        poses: &Poses,
        x: &Point3<f64>,
        k: usize,
    ) -> Option<RdfJet> {
        let mut jet = self.attached.get(k)?.jet(panda, poses, x)?;
        jet.query.attached = Some(k);
        Some(jet)
    }

    /// Every link's bounding sphere at the configuration of `poses` (the rest of the array
    /// unused).
    pub(crate) fn spheres(&self, poses: &Poses) -> [Sphere; crate::robot::MAX_LINKS] {
        let mut out = [Sphere::NONE; crate::robot::MAX_LINKS];
        for ((s, l), b) in out.iter_mut().zip(&self.links).zip(&self.bounds) {
            *s = Sphere {
                centre: poses.get(l.link) * b.centre,
                radius: b.radius,
                floor: b.floor,
            };
        }
        out
    }

    /// The smallest of the links' sphere bounds at `x`: a rigorous lower bound of the learned
    /// distance from the robot, which the cloud searches start from.
    fn lower_bound(&self, spheres: &[Sphere], x: &Point3<f64>) -> f64 {
        spheres[..self.links.len()]
            .iter()
            .map(|s| s.at(x))
            .fold(f64::INFINITY, f64::min)
    }

    /// A rigorous lower bound of link `k`'s learned distance to the base-frame point `x`.
    #[inline]
    pub(crate) fn link_bound(&self, poses: &Poses, k: usize, x: &Point3<f64>) -> f64 {
        let y = poses.get(self.links[k].link).inverse_transform_point(x);
        self.bounds[k].at(&y.coords)
    }
}

/// The robot against a fixed set of scene points as a configuration-space distance
/// (`fields::ConfigDistanceField<7>`): `Γ(q) = min_points Γ_R(x, q)`, with the analytic gradient
/// and Hessian of the closest point and link. Nonsmooth where the closest point or link
/// switches, as in the paper.
#[derive(Debug, Clone, Copy)]
pub struct RobotCloudDistance<'a> {
    /// The robot.
    pub panda: &'a Panda,
    /// Its distance field.
    pub rdf: &'a RobotSdf,
    /// Scene points (base frame), at least one.
    pub points: &'a [Point3<f64>],
    /// Search the cloud with [`RobotSdf::cloud_query_par`] (blocks of points on every core;
    /// for clouds of many thousand points) instead of [`RobotSdf::cloud_query`].
    pub parallel: bool,
    /// The runs of `points` made once ([`CloudRuns`]), for the sequential search to reuse
    /// ([`RobotSdf::cloud_query_runs`]: the same answer). Used only if they are of the very
    /// slice `points` (the same address and length); otherwise, and for the parallel search,
    /// ignored.
    pub runs: Option<&'a CloudRuns<'a>>,
}

impl RobotCloudDistance<'_> {
    fn closest(&self, poses: &Poses) -> Option<(usize, RdfQuery)> {
        if self.parallel {
            return self.rdf.cloud_query_par(self.panda, poses, self.points);
        }
        match self.runs {
            Some(runs) if std::ptr::eq(runs.points(), self.points) => {
                self.rdf.cloud_query_runs(self.panda, poses, runs)
            }
            _ => self.rdf.cloud_query(self.panda, poses, self.points),
        }
    }
}

impl ConfigDistanceField<ARM_JOINTS> for RobotCloudDistance<'_> {
    fn distance_grad_hess_q(
        &self,
        q: &Vector<ARM_JOINTS>,
    ) -> (f64, Vector<ARM_JOINTS>, Matrix<ARM_JOINTS>) {
        let poses = self.panda.forward_kinematics(q);
        match self.closest(&poses) {
            Some((k, _)) => {
                let jet = self
                    .rdf
                    .query_with_hessian(self.panda, &poses, &self.points[k]);
                (jet.query.distance, jet.query.grad_q, jet.hess_q)
            }
            None => (
                f64::INFINITY,
                Vector::<ARM_JOINTS>::zeros(),
                Matrix::<ARM_JOINTS>::zeros(),
            ),
        }
    }

    fn distance_and_grad_q(&self, q: &Vector<ARM_JOINTS>) -> (f64, Vector<ARM_JOINTS>) {
        let poses = self.panda.forward_kinematics(q);
        match self.closest(&poses) {
            Some((_, r)) => (r.distance, r.grad_q),
            None => (f64::INFINITY, Vector::<ARM_JOINTS>::zeros()),
        }
    }
}
