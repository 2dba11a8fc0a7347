//! The Panda's configuration-space distance field (issue 23): its data made once and cached,
//! saved as `model.{json,safetensors}`, and measured against the reference on held-back pairs
//! of a point and a configuration.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use cdf::{
    Cdf, CdfConfig, CdfData, CdfNet, ContactSet, DistillConfig, Estimate, Grid, NO_TOUCH,
    PointConfigField, contacts, distillation_samples, reference_distance, train_distilled,
};
use fields::Vector;
use kinematics_panda::{ARM_JOINTS, COLLISION_STL, PANDA_URDF, Panda, RobotHulls};
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::model_file::{TensorFile, read_json, write_json, write_tensors};

/// The format name of the data's file.
pub const FORMAT: &str = "sdt-cdf-data";
/// Its version; part of the cache key.
pub const VERSION: u32 = 3;

/// The JSON half of the data's file: how they were made, the grid, the pieces, and how many
/// prefixes each node holds per piece (the tensor `prefixes` holds them all, in node then
/// piece order, and `normals` the touching set's normal at each, laid out the same).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CdfMeta {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// The settings, as text (see [`describe`]).
    pub config: BTreeMap<String, String>,
    /// The grid: `[r0, z0, spacing]` and `[nr, nz]`.
    pub grid: ([f64; 3], [usize; 2]),
    /// Per piece: its link's name and its prefix length.
    pub contacts: Vec<(String, usize)>,
    /// Joint limits.
    pub limits: Vec<[f64; 2]>,
    /// Prefixes per node and piece, node-major.
    pub counts: Vec<usize>,
    /// The cache key the data were made for.
    pub cache_key: String,
}

/// The settings as sorted text.
pub fn describe(c: &CdfConfig) -> BTreeMap<String, String> {
    BTreeMap::from([
        ("r".into(), format!("{:?}", c.r)),
        ("z".into(), format!("{:?}", c.z)),
        ("spacing".into(), c.spacing.to_string()),
        ("starts".into(), c.starts.to_string()),
        ("seed".into(), c.seed.to_string()),
        ("tolerance".into(), c.tolerance.to_string()),
        ("iterations".into(), c.iterations.to_string()),
        ("max_step".into(), c.max_step.to_string()),
    ])
}

/// The cache key: the format version, the settings, the robot's description and meshes.
pub fn cache_key(config: &CdfConfig) -> String {
    let mut key =
        crate::cache::KeyHasher::new(&format!("{FORMAT} v{VERSION} {:?}", describe(config)))
            .bytes(PANDA_URDF.as_bytes());
    for (name, bytes) in COLLISION_STL {
        key = key.text(name).bytes(bytes);
    }
    key.hex()
}

/// Writes `data` to `dir/model.{json,safetensors}`.
pub fn save(dir: &Path, panda: &Panda, data: &CdfData, key: &str) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut values = Vec::with_capacity(data.stored() * ARM_JOINTS);
    let mut normals = Vec::with_capacity(data.stored() * ARM_JOINTS);
    let mut counts = Vec::new();
    for sets in &data.nodes {
        for s in sets {
            counts.push(s.len());
            values.extend_from_slice(&s.prefixes);
            normals.extend_from_slice(&s.normals);
        }
    }
    let g = data.grid;
    let meta = CdfMeta {
        format: FORMAT.into(),
        version: VERSION,
        config: describe(&data.config),
        grid: ([g.r0, g.z0, g.spacing], [g.nr, g.nz]),
        contacts: data
            .contacts
            .iter()
            .map(|c| (panda.link_names()[c.link.0].clone(), c.joints))
            .collect(),
        limits: data.limits.to_vec(),
        counts,
        cache_key: key.into(),
    };
    let n = values.len();
    write_tensors(
        &dir.join("model.safetensors"),
        &[
            ("prefixes".into(), vec![n], values),
            ("normals".into(), vec![n], normals),
        ],
    )?;
    write_json(&dir.join("model.json"), &meta)?;
    Ok(())
}

/// Reads what [`save`] wrote, checked against `panda` and `hulls` (the same pieces, prefix
/// lengths and limits) and against `config`.
pub fn load(
    dir: &Path,
    panda: &Panda,
    hulls: &RobotHulls,
    config: &CdfConfig,
) -> Result<(CdfData, String)> {
    let meta: CdfMeta = read_json(&dir.join("model.json"), FORMAT, VERSION)?;
    let expect = contacts(panda, hulls);
    let names: Vec<(String, usize)> = expect
        .iter()
        .map(|c| (panda.link_names()[c.link.0].clone(), c.joints))
        .collect();
    if meta.contacts != names {
        bail!(
            "{}: the data's pieces {:?} are not this robot's {names:?}",
            dir.display(),
            meta.contacts
        );
    }
    if meta.limits != panda.limits().to_vec() {
        bail!(
            "{}: the data were made with other joint limits",
            dir.display()
        );
    }
    if meta.config != describe(config) {
        bail!("{}: the data were made with other settings", dir.display());
    }
    let ([r0, z0, spacing], [nr, nz]) = meta.grid;
    let grid = Grid {
        r0,
        z0,
        spacing,
        nr,
        nz,
    };
    if meta.counts.len() != grid.len() * expect.len() {
        bail!(
            "{}: {} counts for {} nodes and {} pieces",
            dir.display(),
            meta.counts.len(),
            grid.len(),
            expect.len()
        );
    }
    let total: usize = meta
        .counts
        .iter()
        .zip(expect.iter().cycle())
        .map(|(n, c)| n * c.joints)
        .sum();
    let tensors = TensorFile::open(&dir.join("model.safetensors"))?;
    let values = tensors.read("prefixes", &[total])?;
    let normal_values = tensors.read("normals", &[total])?;
    let mut at = 0;
    let mut nodes = Vec::with_capacity(grid.len());
    for node in meta.counts.chunks(expect.len()) {
        let sets = node
            .iter()
            .zip(&expect)
            .map(|(n, c)| {
                let prefixes = values[at..at + n * c.joints].to_vec();
                let normals = normal_values[at..at + n * c.joints].to_vec();
                at += n * c.joints;
                ContactSet {
                    joints: c.joints,
                    prefixes,
                    normals,
                }
            })
            .collect();
        nodes.push(sets);
    }
    let data = CdfData {
        config: *config,
        grid,
        contacts: expect,
        limits: *panda.limits(),
        nodes,
    };
    Ok((data, meta.cache_key))
}

/// What making the data took.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CdfFit {
    /// The cache key.
    pub cache_key: String,
    /// Loaded from the cache.
    pub cached: bool,
    /// Seconds it took to make the data (0 when cached).
    pub seconds: f64,
    /// Nodes of the grid.
    pub nodes: usize,
    /// Touching prefixes stored, per piece (by link name) and in all.
    pub stored: BTreeMap<String, usize>,
    /// In all.
    pub total: usize,
}

/// The data of `config`, from the cache under `cache_root/cdf/` or made and stored there.
pub fn fit_or_load(
    panda: &Panda,
    hulls: &RobotHulls,
    config: &CdfConfig,
    cache_root: &Path,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<(CdfData, CdfFit)> {
    let key = cache_key(config);
    let dir = cache_root.join("cdf").join(&key[..16]);
    let mut seconds = 0.0;
    let fetched = crate::cache::fit_or_load(
        &dir,
        "model.json",
        |dir| match load(dir, panda, hulls, config) {
            Ok((data, k)) if k == key => crate::cache::Cached::Hit(data),
            Ok(_) => crate::cache::Cached::Absent,
            Err(e) if dir.join("model.json").exists() => {
                crate::cache::Cached::Unreadable(format!("{e:#}"))
            }
            Err(_) => crate::cache::Cached::Absent,
        },
        |_| {
            let start = Instant::now();
            let data = CdfData::generate(panda, hulls, config, &progress)?;
            seconds = start.elapsed().as_secs_f64();
            Ok(data)
        },
        |dir, data| save(dir, panda, data, &key),
    )?;
    let data = fetched.value;
    let mut stored = BTreeMap::new();
    for sets in &data.nodes {
        for (s, c) in sets.iter().zip(&data.contacts) {
            *stored
                .entry(panda.link_names()[c.link.0].clone())
                .or_insert(0) += s.len();
        }
    }
    let fit = CdfFit {
        cache_key: key,
        cached: fetched.cached,
        seconds,
        nodes: data.grid.len(),
        total: data.stored(),
        stored,
    };
    Ok((data, fit))
}

/// Errors (rad) of the field against the reference, `field − reference`, over some pairs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Pairs.
    pub count: usize,
    /// Mean error (bias).
    pub mean: f64,
    /// Mean absolute error.
    pub mae: f64,
    /// 95th percentile of the absolute error.
    pub p95: f64,
}

/// The mean and the 95th percentile of `values` (0 for none).
fn mean_and_p95(mut values: Vec<f64>) -> (f64, f64) {
    values.sort_by(f64::total_cmp);
    let mean = values.iter().sum::<f64>() / values.len().max(1) as f64;
    let at = ((values.len() as f64 * 0.95) as usize).min(values.len().saturating_sub(1));
    (mean, values.get(at).copied().unwrap_or(0.0))
}

impl ErrorStats {
    fn of(errors: &[f64]) -> Self {
        let (mae, p95) = mean_and_p95(errors.iter().map(|e| e.abs()).collect());
        Self {
            count: errors.len(),
            mean: errors.iter().sum::<f64>() / errors.len().max(1) as f64,
            mae,
            p95,
        }
    }
}

/// The field measured on held-back pairs (issue 23's quality list).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CdfQuality {
    /// Pairs drawn.
    pub pairs: usize,
    /// Pairs with a reference (some projection reached the point).
    pub with_reference: usize,
    /// Pairs where the field knew no touching configuration.
    pub unknown: usize,
    /// Error of `|Γ|` where the reference is within 0.3 rad.
    pub near: ErrorStats,
    /// Error of `|Γ|` beyond.
    pub far: ErrorStats,
    /// Mean and 95th percentile of `|‖∇Γ‖ − 1|`.
    pub eikonal: (f64, f64),
    /// For a signed field, the fraction of pairs where the sign of `Γ` is that of the exact
    /// distance (negative inside the robot); `None` for an unsigned field, which `CdfCloud`
    /// signs from the exact distance itself.
    pub sign_agrees: Option<f64>,
    /// Fraction of pairs where `q − Γ∇Γ` puts a piece within 1 cm of the point.
    pub lands_within_1cm: f64,
    /// Seconds asking the field (and checking where it lands) took.
    pub seconds: f64,
}

/// A held-back pair of a point and a configuration with its reference distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldBack {
    /// The point (base frame).
    pub p: Point3<f64>,
    /// The configuration.
    pub q: Vector<ARM_JOINTS>,
    /// [`reference_distance`] (rad, ≥ 0).
    pub reference: f64,
    /// Whether the point is inside the robot at `q` (by the exact distance).
    pub inside: bool,
}

/// Draws `pairs` seeded pairs and finds their references: points uniform in the cylinder
/// shell `r ∈ [0.2, 0.8] m`, `z ∈ [0, 1] m` at any angle; configurations uniform within the
/// limits for the even pairs, and for the odd ones near the touching set (a uniform
/// configuration projected onto a random piece's touching set, then moved up to 0.3 rad
/// along a random direction of its prefix), since uniform ones rarely bring the robot near a
/// point. The reference is [`reference_distance`] from 16 starts within 0.5 rad of the
/// configuration; pairs no projection reaches are left out.
pub fn held_back(panda: &Panda, hulls: &RobotHulls, pairs: usize, seed: u64) -> Vec<HeldBack> {
    let limits = *panda.limits();
    let cs = contacts(panda, hulls);
    (0..pairs)
        .into_par_iter()
        .filter_map(|k| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(k as u64);
            let (r, a, z) = (
                rng.random_range(0.2..0.8),
                rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
                rng.random_range(0.0..1.0),
            );
            let p = Point3::new(r * a.cos(), r * a.sin(), z);
            let mut q =
                Vector::<ARM_JOINTS>::from_fn(|i, _| rng.random_range(limits[i][0]..limits[i][1]));
            if k % 2 == 1 {
                let c = &cs[rng.random_range(0..cs.len())];
                let t = cdf::project_to_touching(panda, hulls, c, &p, &q, 1e-4, 40, 0.3)?;
                let mut dir = Vector::<ARM_JOINTS>::zeros();
                for i in 0..c.joints {
                    dir[i] = rng.sample::<f64, _>(rand_distr::StandardNormal);
                }
                let step = rng.random_range(0.0..0.3) / dir.norm().max(1e-12);
                q = t + dir * step;
                for i in 0..ARM_JOINTS {
                    q[i] = q[i].clamp(limits[i][0], limits[i][1]);
                }
            }
            let (reference, _) =
                reference_distance(panda, hulls, &p, &q, 16, 0.5, seed ^ k as u64)?;
            let inside = hulls.posed(&panda.forward_kinematics(&q)).contains(&p);
            Some(HeldBack {
                p,
                q,
                reference,
                inside,
            })
        })
        .collect()
}

/// One held-back pair measured.
struct Pair {
    /// `|Γ|` minus the reference (rad).
    error: f64,
    /// The reference (rad).
    reference: f64,
    /// `‖∇Γ‖`.
    grad_norm: f64,
    /// Whether the field knew a touching configuration.
    known: bool,
    /// Whether the sign of `Γ` is the exact distance's (`Γ = 0` counts as either).
    sign_agrees: bool,
    /// Whether `q − Γ∇Γ` puts a piece within 1 cm of the point.
    lands: bool,
}

/// Measures `field` on the pairs `held` (of `drawn` drawn, see [`held_back`]): the error of
/// `|Γ|` against the reference near the zero set and far, the Eikonal error, the sign
/// against the exact distance (for a signed field), and whether `q − Γ∇Γ` lands within 1 cm
/// of touching the point.
pub fn measure<F: PointConfigField>(
    field: &F,
    panda: &Panda,
    hulls: &RobotHulls,
    held: &[HeldBack],
    drawn: usize,
) -> CdfQuality {
    let start = Instant::now();
    let cs = contacts(panda, hulls);
    let rows: Vec<Option<Pair>> = held
        .par_iter()
        .map(|h| {
            let jet = field.jet(&h.p, &h.q, false).ok()?;
            let known = jet.distance.abs() < NO_TOUCH;
            let landed = h.q - jet.grad * jet.distance;
            let poses = panda.forward_kinematics(&landed);
            let robot = hulls.posed(&poses);
            let lands = cs
                .iter()
                .map(|c| robot.piece_point_distance(c.piece, &h.p).0.abs())
                .fold(f64::INFINITY, f64::min)
                <= 0.01;
            Some(Pair {
                error: jet.distance.abs() - h.reference,
                reference: h.reference,
                grad_norm: jet.grad.norm(),
                known,
                sign_agrees: jet.distance == 0.0 || (jet.distance < 0.0) == h.inside,
                lands,
            })
        })
        .collect();
    let got: Vec<_> = rows.iter().flatten().collect();
    let known: Vec<_> = got.iter().filter(|r| r.known).collect();
    let errors = |near: bool| -> Vec<f64> {
        known
            .iter()
            .filter(|r| (r.reference < 0.3) == near)
            .map(|r| r.error)
            .collect()
    };
    let eikonal = mean_and_p95(known.iter().map(|r| (r.grad_norm - 1.0).abs()).collect());
    let n = known.len().max(1) as f64;
    CdfQuality {
        pairs: drawn,
        with_reference: got.len(),
        unknown: got.len() - known.len(),
        near: ErrorStats::of(&errors(true)),
        far: ErrorStats::of(&errors(false)),
        eikonal,
        sign_agrees: field
            .is_signed()
            .then(|| known.iter().filter(|r| r.sign_agrees).count() as f64 / n),
        lands_within_1cm: known.iter().filter(|r| r.lands).count() as f64 / n,
        seconds: start.elapsed().as_secs_f64(),
    }
}

/// The distilled network's settings as sorted text (with the teacher's estimate).
pub fn describe_distill(config: &DistillConfig, teacher: Estimate) -> BTreeMap<String, String> {
    let t = &config.train;
    BTreeMap::from([
        ("teacher".into(), format!("{teacher:?}")),
        ("samples".into(), config.samples.to_string()),
        ("near_fraction".into(), config.near_fraction.to_string()),
        ("noise".into(), config.noise.to_string()),
        ("seed".into(), config.seed.to_string()),
        ("hidden".into(), format!("{:?}", t.hidden)),
        ("activation".into(), format!("{:?}", t.activation)),
        ("epochs".into(), t.epochs.to_string()),
        ("batch_size".into(), t.batch_size.to_string()),
        (
            "learning_rate".into(),
            format!("{} → {}", t.learning_rate, t.final_learning_rate),
        ),
        ("clamp".into(), t.clamp.to_string()),
        ("loss_weights".into(), format!("{:?}", t.loss_weights)),
        (
            "batch_near".into(),
            format!("{} within {}", t.near_fraction, t.band),
        ),
        ("train_seed".into(), t.seed.to_string()),
        ("dtype".into(), format!("{:?}", t.dtype)),
    ])
}

/// What distilling the network took (as recorded when it was trained, also when cached).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CdfNetFit {
    /// The cache key (the teacher's data key, the teacher's estimate and the settings).
    pub cache_key: String,
    /// Loaded from the cache.
    pub cached: bool,
    /// Samples labelled.
    pub samples: usize,
    /// Of which near the touching set, and inside the robot.
    pub near_samples: usize,
    /// Of which inside the robot.
    pub inside_samples: usize,
    /// Seconds labelling took.
    pub label_seconds: f64,
    /// Seconds training took.
    pub train_seconds: f64,
    /// Mean loss per epoch.
    pub loss_history: Vec<f64>,
}

/// The network distilled from `teacher` (whose data have the cache key `data_key`), from the
/// cache under `cache_root/cdf-net/` or distilled and stored there (`model.{json,safetensors}`
/// in the network-field format, with what training took in its provenance).
#[allow(clippy::too_many_arguments)]
pub fn distill_or_load(
    teacher: &Cdf,
    data_key: &str,
    panda: &Panda,
    hulls: &RobotHulls,
    config: &DistillConfig,
    cache_root: &Path,
    progress: impl FnMut(usize, f64),
) -> Result<(CdfNet, CdfNetFit)> {
    let settings = describe_distill(config, teacher.estimate());
    let key = crate::cache::KeyHasher::new(&format!("sdt-cdf-net v2 {settings:?}"))
        .text(data_key)
        .hex();
    let dir = cache_root.join("cdf-net").join(&key[..16]);
    let grid = teacher.data().grid;
    let read = |dir: &Path| -> Result<(CdfNet, CdfNetFit)> {
        let (weights, meta) = crate::sdf_file::load_mlp_weights(dir)?;
        let text = |name: &str| -> Result<&String> {
            meta.provenance
                .get(name)
                .with_context(|| format!("{}: no `{name}` in its provenance", dir.display()))
        };
        let fit: CdfNetFit = serde_json::from_str(text("fit")?)
            .with_context(|| format!("{}: its training record", dir.display()))?;
        if text("cache_key")? != &key {
            bail!("{}: made for another key", dir.display());
        }
        Ok((
            CdfNet::new(weights, grid)?,
            CdfNetFit {
                cached: true,
                ..fit
            },
        ))
    };
    let fetched = crate::cache::fit_or_load(
        &dir,
        "model.json",
        |dir| match read(dir) {
            Ok(hit) => crate::cache::Cached::Hit(hit),
            Err(e) if dir.join("model.json").exists() => {
                crate::cache::Cached::Unreadable(format!("{e:#}"))
            }
            Err(_) => crate::cache::Cached::Absent,
        },
        |_| {
            let start = Instant::now();
            let samples = distillation_samples(teacher, panda, hulls, config)?;
            let label_seconds = start.elapsed().as_secs_f64();
            let start = Instant::now();
            let (net, report) = train_distilled(teacher, &samples, config, progress)?;
            let fit = CdfNetFit {
                cache_key: key.clone(),
                cached: false,
                samples: samples.values.len(),
                near_samples: samples.near,
                inside_samples: samples.inside,
                label_seconds,
                train_seconds: start.elapsed().as_secs_f64(),
                loss_history: report.loss_history,
            };
            Ok((net, fit))
        },
        |dir, (net, fit)| {
            let mut provenance = settings.clone();
            provenance.insert("cache_key".into(), key.clone());
            provenance.insert("fit".into(), serde_json::to_string(fit)?);
            crate::sdf_file::save_mlp(dir, net.weights(), None, provenance)?;
            Ok(())
        },
    )?;
    Ok(fetched.value)
}

/// The answer of `panda-query --field cdf|cdf-net` (format in the README): per configuration
/// every link's pose, and per point `{"cdf", "exact", "grad_q"}`: the field's signed distance
/// (rad; an unsigned field signed by whether the point is inside the robot's hulls), the
/// exact mesh distance (m) and `∇_q Γ`; `"cdf"` is `null` where the field knows no touching
/// configuration (the point beyond the robot's reach or its grid).
pub fn answer_query<F: PointConfigField>(
    field: &F,
    panda: &Panda,
    meshes: &kinematics_panda::RobotMeshes,
    hulls: &RobotHulls,
    input: &crate::panda::QueryInput,
) -> serde_json::Value {
    let configs: Vec<serde_json::Value> = input
        .configs
        .iter()
        .map(|q| {
            let poses = panda.forward_kinematics(q);
            let robot = hulls.posed(&poses);
            let points: Vec<serde_json::Value> = input
                .points
                .iter()
                .map(|x| {
                    let (exact, _) = meshes.distance(&poses, x);
                    let jet = field.jet(x, q, false).ok().filter(|j| j.distance.abs() < NO_TOUCH);
                    let jet = jet.map(|j| {
                        if !field.is_signed() && robot.contains(x) {
                            j.negated()
                        } else {
                            j
                        }
                    });
                    serde_json::json!({
                        "cdf": jet.map(|j| j.distance),
                        "exact": exact,
                        "grad_q": jet.map_or(vec![0.0; ARM_JOINTS], |j| j.grad.as_slice().to_vec()),
                    })
                })
                .collect();
            serde_json::json!({ "link_poses": crate::panda::link_poses(panda, &poses), "points": points })
        })
        .collect();
    serde_json::json!({ "configs": configs })
}

/// A field at one point over two joints of a configuration, as a 2-D field for contouring:
/// `Γ(p, q)` signed (an unsigned field by the hulls), [`NO_TOUCH`] where unknown.
struct JointSlice<'a, F> {
    field: &'a F,
    panda: &'a Panda,
    hulls: &'a RobotHulls,
    p: Point3<f64>,
    q: Vector<ARM_JOINTS>,
    joints: (usize, usize),
    /// The exact distance (m) instead of the field.
    exact: bool,
}

impl<F: PointConfigField> fields::DistanceField<2> for JointSlice<'_, F> {
    fn distance_and_gradient(&self, x: &nalgebra::Vector2<f64>) -> (f64, nalgebra::Vector2<f64>) {
        let mut q = self.q;
        q[self.joints.0] = x.x;
        q[self.joints.1] = x.y;
        let d = || {
            self.hulls
                .posed(&self.panda.forward_kinematics(&q))
                .point_distance(&self.p)
                .0
        };
        let value = if self.exact {
            d()
        } else {
            let v = self
                .field
                .jet(&self.p, &q, false)
                .map_or(NO_TOUCH, |j| j.distance);
            if !self.field.is_signed() && v.abs() < NO_TOUCH && d() < 0.0 {
                -v
            } else {
                v
            }
        };
        // Contours need values only.
        (value, nalgebra::Vector2::zeros())
    }
}

/// Writes two figures of the level sets of the distilled `net` (red) at the point `p` over
/// the joints `joints` (0-based) of `q`, the rest of `q` fixed: `name.svg` against the
/// `teacher` (black) at 0, 0.25, 0.5, 1 and 1.5 rad, and `name-zero.svg`, its zero level
/// against the exact touching set (black: where the hulls' distance to `p` is zero).
#[allow(clippy::too_many_arguments)]
pub fn level_sets_svg<T: PointConfigField>(
    dir: &Path,
    name: &str,
    teacher: &T,
    net: &CdfNet,
    panda: &Panda,
    hulls: &RobotHulls,
    p: &Point3<f64>,
    q: &Vector<ARM_JOINTS>,
    joints: (usize, usize),
) -> Result<()> {
    let limits = panda.limits();
    let grid = metrics::sdf::Grid2 {
        lower: nalgebra::Vector2::new(limits[joints.0][0], limits[joints.1][0]),
        upper: nalgebra::Vector2::new(limits[joints.0][1], limits[joints.1][1]),
        resolution: 121,
    };
    let slice = |exact| JointSlice {
        field: net,
        panda,
        hulls,
        p: *p,
        q: *q,
        joints,
        exact,
    };
    let taught = JointSlice {
        field: teacher,
        panda,
        hulls,
        p: *p,
        q: *q,
        joints,
        exact: false,
    };
    let axes = (
        format!("q{} [rad]", joints.0 + 1),
        format!("q{} [rad]", joints.1 + 1),
    );
    let at = format!("p = ({:.2}, {:.2}, {:.2}) m", p.x, p.y, p.z);
    let figures = [
        (
            format!("{name}.svg"),
            reports::plot::contours_svg(
                &format!("CDF at {at} (red: network, black: its teacher), 0–1.5 rad"),
                &slice(false),
                &taught,
                &grid,
                &[0.0, 0.25, 0.5, 1.0, 1.5],
                Some((&axes.0, &axes.1)),
            )?,
        ),
        (
            format!("{name}-zero.svg"),
            reports::plot::contours_svg(
                &format!("CDF = 0 at {at} (red: network, black: the robot touches p)"),
                &slice(false),
                &slice(true),
                &grid,
                &[0.0],
                Some((&axes.0, &axes.1)),
            )?,
        ),
    ];
    for (file, svg) in figures {
        let path = dir.join(file);
        crate::files::write_atomic(&path, svg.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
