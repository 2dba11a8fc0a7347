//! The Panda's robot distance field on disk and under test: fit (or load from a settings-hash
//! cache), evaluate against the exact meshes on held-back samples, save, load, draw.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use fields::{DistanceField, Vector};
use kinematics_panda::{
    ARM_JOINTS, COLLISION_STL, LinkSdf, PANDA_URDF, Panda, RdfConfig, RobotMeshes, RobotSdf,
    fit_link, link_samples, surface_samples,
};
use nalgebra::{Point3, Vector2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Version of the cached RDF layout (a directory per link in the `sdt-sdf` format).
pub const RDF_CACHE_VERSION: u32 = 1;
/// Distances below this (m) count as "near the surface" in the reports (issue 8: 3 cm).
pub const NEAR: f64 = 0.03;

/// Error statistics of learned against exact distances.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct ErrStats {
    /// Points.
    pub count: usize,
    /// Mean absolute error (m).
    pub mae: f64,
    /// Root-mean-square error (m).
    pub rmse: f64,
    /// Largest absolute error (m).
    pub max: f64,
}

impl ErrStats {
    fn of(errors: &[f64]) -> Self {
        let n = errors.len().max(1) as f64;
        Self {
            count: errors.len(),
            mae: errors.iter().map(|e| e.abs()).sum::<f64>() / n,
            rmse: (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
            max: errors.iter().map(|e| e.abs()).fold(0.0, f64::max),
        }
    }

    /// Near (`|exact| < NEAR`) and far statistics of `(learned, exact)` pairs.
    fn split(pairs: &[(f64, f64)]) -> (Self, Self) {
        let (near, far): (Vec<_>, Vec<_>) = pairs.iter().partition(|(_, e)| e.abs() < NEAR);
        let err = |v: Vec<&(f64, f64)>| v.iter().map(|(l, e)| l - e).collect::<Vec<_>>();
        (Self::of(&err(near)), Self::of(&err(far)))
    }
}

/// One link's fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkReport {
    /// Link name.
    pub link: String,
    /// Fit samples.
    pub samples: usize,
    /// Unknowns (`n³`).
    pub unknowns: usize,
    /// Wall time of the fit (s).
    pub fit_seconds: f64,
    /// RMS residual on the fit samples (m).
    pub rms_residual: f64,
    /// Held-back samples with `|d| < 3 cm`.
    pub near: ErrStats,
    /// Held-back samples farther out (inside the link's box).
    pub far: ErrStats,
}

/// The whole fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RdfReport {
    /// Basis functions per axis.
    pub n: usize,
    /// The settings, by name.
    pub config: BTreeMap<String, String>,
    /// Cache key.
    pub cache_key: String,
    /// Loaded from the cache.
    pub cached: bool,
    /// Per link.
    pub links: Vec<LinkReport>,
    /// Whole robot (min over links) near the surface: seeded configurations, points on the
    /// posed surface moved along the normal by `N(0, 1 cm)`.
    pub robot_near: ErrStats,
    /// Whole robot in the workspace box, `|d| ≥ 3 cm`.
    pub robot_far: ErrStats,
    /// Configurations of the whole-robot check.
    pub robot_configs: usize,
}

fn describe(config: &RdfConfig) -> BTreeMap<String, String> {
    [
        ("n", config.n.to_string()),
        ("margin_m", config.margin.to_string()),
        ("near_samples", config.near_samples.to_string()),
        ("near_sigma_m", config.near_sigma.to_string()),
        ("uniform_samples", config.uniform_samples.to_string()),
        ("surface_weight", config.surface_weight.to_string()),
        ("surface_band_m", config.surface_band.to_string()),
        ("seed", config.seed.to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// sha256 over the cache layout version, the settings, the URDF and every mesh.
pub fn cache_key(config: &RdfConfig) -> String {
    let mut key = crate::cache::KeyHasher::new(&format!(
        "sdt-rdf v{RDF_CACHE_VERSION} {:?}",
        describe(config)
    ))
    .bytes(PANDA_URDF.as_bytes());
    for (name, bytes) in COLLISION_STL {
        key = key.text(name).bytes(bytes);
    }
    key.hex()
}

/// Saves every link's field to `dir/<link name>/model.{json,safetensors}`.
pub fn save(dir: &Path, panda: &Panda, rdf: &RobotSdf, key: &str) -> Result<()> {
    for l in rdf.links() {
        let name = &panda.link_names()[l.link.0];
        let mut prov = BTreeMap::new();
        prov.insert("link".to_string(), name.clone());
        prov.insert("cache_key".to_string(), key.to_string());
        prov.insert("frame".to_string(), "link".to_string());
        crate::sdf_file::save_bernstein(&dir.join(name), &l.field, None, prov)
            .with_context(|| format!("saving the field of {name}"))?;
    }
    Ok(())
}

/// Loads the fields saved by [`save`] for every link of `meshes`.
pub fn load(dir: &Path, panda: &Panda, meshes: &RobotMeshes) -> Result<RobotSdf> {
    let mut links = Vec::new();
    for m in meshes.links() {
        let name = &panda.link_names()[m.link.0];
        let (field, _) = crate::sdf_file::load(&dir.join(name))
            .with_context(|| format!("loading the field of {name} from {}", dir.display()))?;
        let crate::sdf_file::LoadedSdf::Bernstein3(field) = field else {
            bail!(
                "{}: the model of {name} is not a 3-D Bernstein field",
                dir.display()
            );
        };
        links.push(LinkSdf {
            link: m.link,
            field,
        });
    }
    Ok(RobotSdf::from_links(links)?)
}

/// Evaluates a robot field: per link on held-back samples of its box, and for the whole robot
/// at seeded configurations.
fn evaluate(
    panda: &Panda,
    meshes: &RobotMeshes,
    rdf: &RobotSdf,
    config: &RdfConfig,
) -> (Vec<(ErrStats, ErrStats)>, ErrStats, ErrStats, usize) {
    let per_link = meshes
        .links()
        .iter()
        .zip(rdf.links())
        .map(|(m, l)| {
            let pairs: Vec<(f64, f64)> = link_samples(m, config, 1)
                .iter()
                .map(|y| {
                    (
                        l.field.distance(y),
                        m.signed_distance_local(&Point3::from(*y)),
                    )
                })
                .collect();
            ErrStats::split(&pairs)
        })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x005E_ED0F_0B07);
    let limits = *panda.limits();
    let configs = 10;
    let (mut near, mut far) = (Vec::new(), Vec::new());
    for _ in 0..configs {
        let q = Vector::<ARM_JOINTS>::from_fn(|i, _| rng.random_range(limits[i][0]..limits[i][1]));
        let poses = panda.forward_kinematics(&q);
        for m in meshes.links() {
            let pose = poses.get(m.link);
            for (p, n) in surface_samples(m, 60, &mut rng) {
                let offset: f64 = rng.random_range(-NEAR..NEAR);
                let x = pose * (p + n * offset);
                let (exact, _) = meshes.distance(&poses, &x);
                let learned = rdf.query(panda, &poses, &x).distance;
                if exact.abs() < NEAR {
                    near.push(learned - exact);
                }
            }
        }
        for _ in 0..300 {
            let x = Point3::new(
                rng.random_range(-0.8..0.8),
                rng.random_range(-0.8..0.8),
                rng.random_range(-0.1..1.2),
            );
            let (exact, _) = meshes.distance(&poses, &x);
            if exact.abs() >= NEAR {
                far.push(rdf.query(panda, &poses, &x).distance - exact);
            }
        }
    }
    (per_link, ErrStats::of(&near), ErrStats::of(&far), configs)
}

/// Fits (or loads from `cache_root/rdf/<key>/`) the robot distance field and evaluates it.
/// `progress(done, total)` after each link.
pub fn fit_or_load(
    panda: &Panda,
    meshes: &RobotMeshes,
    config: &RdfConfig,
    cache_root: &Path,
    mut progress: impl FnMut(usize, usize),
) -> Result<(RobotSdf, RdfReport)> {
    let key = cache_key(config);
    let dir = cache_root.join("rdf").join(&key[..16]);
    let look_up = |dir: &Path| {
        let Ok(text) = std::fs::read_to_string(dir.join("report.json")) else {
            return crate::cache::Cached::Absent;
        };
        match serde_json::from_str::<RdfReport>(&text) {
            Ok(report) if report.cache_key != key => crate::cache::Cached::Absent,
            Ok(report) => match load(dir, panda, meshes) {
                Ok(rdf) => crate::cache::Cached::Hit((
                    rdf,
                    RdfReport {
                        cached: true,
                        ..report
                    },
                )),
                Err(e) => crate::cache::Cached::Unreadable(format!("{e:#}")),
            },
            Err(e) => crate::cache::Cached::Unreadable(format!("report.json: {e}")),
        }
    };
    let fit = |_: Option<&str>| -> Result<(RobotSdf, RdfReport)> {
        let total = meshes.links().len();
        let mut links = Vec::with_capacity(total);
        let mut timing = Vec::with_capacity(total);
        for (k, m) in meshes.links().iter().enumerate() {
            let start = Instant::now();
            let (l, f) = fit_link(m, config)?;
            timing.push((f, start.elapsed().as_secs_f64()));
            links.push(l);
            progress(k + 1, total);
        }
        let rdf = RobotSdf::from_links(links)?;
        let (per_link, robot_near, robot_far, robot_configs) =
            evaluate(panda, meshes, &rdf, config);
        let report = RdfReport {
            n: config.n,
            config: describe(config),
            cache_key: key.clone(),
            cached: false,
            links: meshes
                .links()
                .iter()
                .zip(timing)
                .zip(per_link)
                .map(|((m, (f, secs)), (near, far))| LinkReport {
                    link: panda.link_names()[m.link.0].clone(),
                    samples: f.samples,
                    unknowns: f.stats.unknowns,
                    fit_seconds: secs,
                    rms_residual: f.stats.rms_value_residual,
                    near,
                    far,
                })
                .collect(),
            robot_near,
            robot_far,
            robot_configs,
        };
        Ok((rdf, report))
    };
    let store = |stage: &Path, (rdf, report): &(RobotSdf, RdfReport)| {
        save(stage, panda, rdf, &key)?;
        crate::files::write_atomic(
            &stage.join("report.json"),
            serde_json::to_string_pretty(report)?.as_bytes(),
        )
        .context("writing report.json")
    };
    let fetched = crate::cache::fit_or_load(&dir, "report.json", look_up, fit, store)?;
    Ok(fetched.value)
}

/// A vertical plane `y = y0` of a 3-D distance, as a 2-D field over `(x, z)`.
struct Plane<F: Fn(&Point3<f64>) -> f64> {
    y0: f64,
    value: F,
}

impl<F: Fn(&Point3<f64>) -> f64> DistanceField<2> for Plane<F> {
    fn distance_and_gradient(&self, p: &Vector2<f64>) -> (f64, Vector2<f64>) {
        // Contours need values only.
        (
            (self.value)(&Point3::new(p.x, self.y0, p.y)),
            Vector2::zeros(),
        )
    }
}

/// Contours of the learned (red) and exact (black) whole-robot distance in the plane `y = 0` at
/// configuration `q` (the paper's Fig. 4), levels 0, 2, 5, 10 and 20 cm, as SVG.
pub fn contours_svg(
    path: &Path,
    panda: &Panda,
    meshes: &RobotMeshes,
    rdf: &RobotSdf,
    q: &Vector<ARM_JOINTS>,
) -> Result<()> {
    let poses = panda.forward_kinematics(q);
    let learned = Plane {
        y0: 0.0,
        value: |x: &Point3<f64>| rdf.query(panda, &poses, x).distance,
    };
    let exact = Plane {
        y0: 0.0,
        value: |x: &Point3<f64>| meshes.distance(&poses, x).0,
    };
    let grid = metrics::sdf::Grid2 {
        lower: Vector2::new(-0.4, -0.1),
        upper: Vector2::new(1.0, 1.3),
        resolution: 141,
    };
    let svg = reports::plot::contours_svg(
        "Panda RDF in the plane y = 0 (red: learned, black: meshes)",
        &learned,
        &exact,
        &grid,
        &[0.0, 0.02, 0.05, 0.1, 0.2],
        Some(("x [m]", "z [m]")),
    )?;
    crate::files::write_atomic(path, svg.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

/// The Panda's "ready" configuration.
pub fn ready() -> Vector<ARM_JOINTS> {
    Vector::<ARM_JOINTS>::from_column_slice(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
}

/// The input of `panda-query`: configurations and the points shared by all of them.
#[derive(Debug, Clone, PartialEq)]
pub struct QueryInput {
    /// Joint configurations (rad), checked against the limits.
    pub configs: Vec<Vector<ARM_JOINTS>>,
    /// Base-frame points (m).
    pub points: Vec<Point3<f64>>,
}

fn numbers(v: &serde_json::Value, what: &str, len: usize) -> Result<Vec<f64>> {
    let a = v
        .as_array()
        .with_context(|| format!("{what} is not an array"))?;
    if a.len() != len {
        bail!("{what} has {} values, expected {len}", a.len());
    }
    a.iter()
        .enumerate()
        .map(|(i, x)| match x.as_f64() {
            Some(f) if f.is_finite() => Ok(f),
            _ => bail!("{what}[{i}] is not a finite number: {x}"),
        })
        .collect()
}

/// Parses and checks `{"configs": [[q1..q7], ...], "points": [[x, y, z], ...]}`; every error
/// names the offending entry.
pub fn parse_query(panda: &Panda, text: &str) -> Result<QueryInput> {
    let v: serde_json::Value = serde_json::from_str(text).context("the input is not valid JSON")?;
    let list = |key: &str| -> Result<&Vec<serde_json::Value>> {
        v.get(key)
            .with_context(|| format!("the input has no \"{key}\" array"))?
            .as_array()
            .with_context(|| format!("\"{key}\" is not an array"))
    };
    let configs = list("configs")?
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let q = numbers(c, &format!("configs[{i}]"), ARM_JOINTS)?;
            panda
                .config(&q)
                .with_context(|| format!("configs[{i}] is not a valid configuration"))
        })
        .collect::<Result<Vec<_>>>()?;
    let points = list("points")?
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let x = numbers(p, &format!("points[{i}]"), 3)?;
            let x = Point3::new(x[0], x[1], x[2]);
            // The distance without overflow (the squares of 1e155 would be infinite).
            let m = x.coords.amax();
            let r = if m > 0.0 { m * (x.coords / m).norm() } else { 0.0 };
            if r > kinematics_panda::QUERY_RANGE {
                bail!(
                    "points[{i}] = [{}, {}, {}] is {r:.3e} m from the base: the robot field answers within {} m of it",
                    formats::fmt(x[0]),
                    formats::fmt(x[1]),
                    formats::fmt(x[2]),
                    kinematics_panda::QUERY_RANGE
                );
            }
            Ok(x)
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(QueryInput { configs, points })
}

/// Every link's pose (4 × 4 row-major, base frame) by link name.
pub fn link_poses(
    panda: &Panda,
    poses: &kinematics_panda::Poses,
) -> serde_json::Map<String, serde_json::Value> {
    panda
        .link_names()
        .iter()
        .zip(poses.all())
        .map(|(name, pose)| {
            let h = pose.to_homogeneous();
            let rows: Vec<f64> = (0..4)
                .flat_map(|r| (0..4).map(move |c| (r, c)))
                .map(|(r, c)| h[(r, c)])
                .collect();
            (name.clone(), serde_json::json!(rows))
        })
        .collect()
}

/// The answer of `panda-query` (format in the README): per configuration every link's pose
/// (4 × 4 row-major, base frame) and per point the learned and exact distance, the closest
/// link of the learned field, `∇_q` and `∇_x`.
pub fn answer_query(
    panda: &Panda,
    meshes: &RobotMeshes,
    rdf: &RobotSdf,
    input: &QueryInput,
) -> serde_json::Value {
    let configs: Vec<serde_json::Value> = input
        .configs
        .iter()
        .map(|q| {
            let poses = panda.forward_kinematics(q);
            let link_poses = link_poses(panda, &poses);
            let points: Vec<serde_json::Value> = input
                .points
                .iter()
                .map(|x| {
                    let r = rdf.query(panda, &poses, x);
                    let (exact, _) = meshes.distance(&poses, x);
                    serde_json::json!({
                        "rdf": r.distance,
                        "exact": exact,
                        "link": panda.link_names()[r.link.0],
                        "grad_q": r.grad_q.as_slice(),
                        "grad_x": r.grad_x.as_slice(),
                    })
                })
                .collect();
            serde_json::json!({ "link_poses": link_poses, "points": points })
        })
        .collect();
    serde_json::json!({ "configs": configs })
}
