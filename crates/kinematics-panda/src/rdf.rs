//! The robot distance field (method.md §2, (15)): one 3-D Bernstein SDF per link, fitted in the
//! link frame to the exact mesh distance, composed as `Γ_R(x, q) = min_k Γ_k(link_from_base(q) x)`
//! with analytic gradients with respect to the point and the joints.

use fields::{DistanceField, Vector};
use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sdf_bp::{BernsteinSdf, FitConfig, FitStats};

use crate::error::PandaError;
use crate::geometry::{LinkMesh, RobotMeshes};
use crate::robot::{ARM_JOINTS, LinkId, Panda, Poses};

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

/// The robot distance field: one Bernstein field per link with a collision mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSdf {
    links: Vec<LinkSdf>,
}

/// The field at one point for one configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RdfQuery {
    /// `Γ_R(x, q)` (m).
    pub distance: f64,
    /// The link that attains the minimum.
    pub link: LinkId,
    /// `∇_x Γ_R` (base frame).
    pub grad_x: Vector3<f64>,
    /// `∇_q Γ_R` (per rad).
    pub grad_q: Vector<ARM_JOINTS>,
}

/// Area-weighted random points on a mesh's surface (link coordinates) with their outward unit
/// normals.
pub fn surface_samples(
    mesh: &LinkMesh,
    count: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<(Point3<f64>, Vector3<f64>)> {
    let tris: Vec<[Point3<f64>; 3]> = mesh.triangles().collect();
    let mut cumulative = Vec::with_capacity(tris.len());
    let mut total = 0.0;
    for [a, b, c] in &tris {
        total += 0.5 * (b - a).cross(&(c - a)).norm();
        cumulative.push(total);
    }
    (0..count)
        .map(|_| {
            let r = rng.random_range(0.0..total);
            let k = cumulative.partition_point(|&c| c < r).min(tris.len() - 1);
            let [a, b, c] = tris[k];
            let (mut u, mut v) = (rng.random::<f64>(), rng.random::<f64>());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            let n = (b - a).cross(&(c - a)).normalize();
            (a + u * (b - a) + v * (c - a), n)
        })
        .collect()
}

/// Box–Muller standard normal.
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The fitting box of a link mesh: its bounds grown by `margin`.
pub fn link_box(mesh: &LinkMesh, margin: f64) -> (Vector<3>, Vector<3>) {
    let (lo, hi) = mesh.local_bounds();
    let m = Vector3::repeat(margin);
    (lo.coords - m, hi.coords + m)
}

/// Seeded sample points of a link's fitting box, link coordinates: `near_samples` surface
/// points moved along their normal by `N(0, near_sigma)` and `uniform_samples` uniform points,
/// all inside the box. `stream` separates independent sets (0 = the fit's own samples).
pub fn link_samples(mesh: &LinkMesh, config: &RdfConfig, stream: u64) -> Vec<Vector<3>> {
    let (lower, upper) = link_box(mesh, config.margin);
    let seed = config.seed
        ^ (mesh.link.0 as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut points = Vec::with_capacity(config.near_samples + config.uniform_samples);
    for (p, n) in surface_samples(mesh, config.near_samples, &mut rng) {
        let x = p + n * (config.near_sigma * normal(&mut rng));
        points.push(
            x.coords
                .zip_zip_map(&lower, &upper, |v, l, u| v.clamp(l, u)),
        );
    }
    for _ in 0..config.uniform_samples {
        points.push(Vector3::from_fn(|i, _| {
            rng.random_range(lower[i]..upper[i])
        }));
    }
    points
}

/// Fits one link's field to the exact mesh distance at its seeded samples.
pub fn fit_link(mesh: &LinkMesh, config: &RdfConfig) -> Result<(LinkSdf, LinkFit), PandaError> {
    let (lower, upper) = link_box(mesh, config.margin);
    let points = link_samples(mesh, config, 0);
    let distances: Vec<f64> = points
        .iter()
        .map(|x| mesh.signed_distance_local(&Point3::from(*x)))
        .collect();
    let mut fit = FitConfig::new(config.n, lower, upper);
    fit.surface_weight = config.surface_weight;
    fit.surface_band = config.surface_band;
    let (field, stats) = sdf_bp::fit(&fit, &points, &distances, None)
        .map_err(|e| PandaError::Fit(format!("link {}: {e}", mesh.link.0)))?;
    Ok((
        LinkSdf {
            link: mesh.link,
            field,
        },
        LinkFit {
            link: mesh.link,
            stats,
            samples: points.len(),
        },
    ))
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
        Ok((Self { links }, fits))
    }

    /// A field from already fitted links (e.g. loaded from a model file).
    pub fn from_links(links: Vec<LinkSdf>) -> Result<Self, PandaError> {
        if links.is_empty() {
            return Err(PandaError::Fit(
                "a robot field needs at least one link".into(),
            ));
        }
        Ok(Self { links })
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

    /// `Γ_R(x, q)` at the configuration whose `poses` are given, with `∇_x` and the analytic
    /// `∇_q`: for the closest link `k`, `∂Γ/∂q_i = −∇_xΓ · (z_i × (x − o_i))` for every joint
    /// `i` that moves `k` (the point seen from the link moves opposite to the link).
    pub fn query(&self, panda: &Panda, poses: &Poses, x: &Point3<f64>) -> RdfQuery {
        let mut best = (f64::INFINITY, Vector3::zeros(), self.links[0].link);
        for l in &self.links {
            let (v, g) = self.link_distance(poses, l, x);
            if v < best.0 {
                best = (v, g, l.link);
            }
        }
        let (distance, grad_x, link) = best;
        let mut grad_q = Vector::<ARM_JOINTS>::zeros();
        for i in 0..ARM_JOINTS {
            if panda.moves(i, link) {
                let z = poses.joint_axis(i);
                grad_q[i] = -grad_x.dot(&z.cross(&(x - poses.joint_anchor(i))));
            }
        }
        RdfQuery {
            distance,
            link,
            grad_x,
            grad_q,
        }
    }
}
