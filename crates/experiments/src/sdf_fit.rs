//! Fitting learned distance fields to the benchmark obstacles, validating them against the
//! exact primitives, and drawing learned against true contours (Fig. 7).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use fields::{DistanceField, Shape2};
use metrics::sdf::{Grid2, sdf_errors, zero_set_hausdorff};
use nalgebra::Vector2;
use scenario::obstacles::{
    BAND_FRACTION, DOMAIN_LOWER, DOMAIN_UPPER, ObstacleDescription, ObstacleKind, SIZE, SdfSamples,
    validation_set,
};
use sdf_bp::{BernsteinSdf, FitConfig};
use serde::{Deserialize, Serialize};

/// Seed of the validation set (independent of every training seed).
pub const VALIDATION_SEED: u64 = 0x5d7_7a11d;
/// Uniform validation points.
pub const VALIDATION_UNIFORM: usize = 20_000;
/// Near-surface validation points.
pub const VALIDATION_NEAR: usize = 20_000;
/// Grid resolution for zero sets and contours.
pub const CONTOUR_RESOLUTION: usize = 401;

/// Validation figures of a learned field (lengths in the obstacle's unit, size 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    /// Validation points (uniform + near-surface).
    pub points: usize,
    /// Of which in the band `|Γ| < band`.
    pub band_points: usize,
    /// The band half-width.
    pub band: f64,
    /// Mean absolute error over all points.
    pub mae: f64,
    /// Largest absolute error.
    pub max_error: f64,
    /// Mean absolute error in the band.
    pub band_mae: f64,
    /// Largest absolute error in the band.
    pub band_max_error: f64,
    /// Mean `|‖∇Γ‖ − 1|`.
    pub eikonal_mean: f64,
    /// Largest `|‖∇Γ‖ − 1|`.
    pub eikonal_max: f64,
    /// Mean gradient angle error, degrees.
    pub angle_mean_deg: f64,
    /// 95th percentile of the gradient angle error, degrees.
    pub angle_p95_deg: f64,
    /// Hausdorff distance between learned and true zero level sets.
    pub hausdorff: f64,
}

/// The report of one fit, written as `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SdfFitReport {
    /// The obstacle, with its exact parameters.
    pub obstacle: ObstacleDescription,
    /// `bp` or `mlp`.
    pub kind: String,
    /// Wall-clock seconds of the fit (or training), this machine, release build.
    pub fit_seconds: f64,
    /// Whether the model came from the cache (then `fit_seconds` is the original fit's).
    pub cached: bool,
    /// Training samples used (the grid points inside the model's box).
    pub training_points: usize,
    /// Validation against the exact primitive.
    pub validation: Validation,
    /// The settings of the fit, by name.
    pub settings: BTreeMap<String, String>,
    /// Training loss per epoch (learned-by-gradient kinds only).
    pub loss_curve: Vec<f64>,
}

/// Validates `learned` against the exact obstacle on the seeded validation set and the grid.
pub fn validate(learned: &impl DistanceField<2>, truth: &Shape2) -> Result<Validation> {
    let v = validation_set(truth, VALIDATION_UNIFORM, VALIDATION_NEAR, VALIDATION_SEED);
    let band = BAND_FRACTION * SIZE;
    let e = sdf_errors(learned, truth, &v.points, band)?;
    let hausdorff = zero_set_hausdorff(learned, truth, &contour_grid())?;
    Ok(Validation {
        points: e.points,
        band_points: e.band_points,
        band,
        mae: e.mae,
        max_error: e.max_error,
        band_mae: e.band_mae,
        band_max_error: e.band_max_error,
        eikonal_mean: e.eikonal_mean,
        eikonal_max: e.eikonal_max,
        angle_mean_deg: e.angle_mean_deg,
        angle_p95_deg: e.angle_p95_deg,
        hausdorff,
    })
}

fn contour_grid() -> Grid2 {
    Grid2 {
        lower: Vector2::from(DOMAIN_LOWER),
        upper: Vector2::from(DOMAIN_UPPER),
        resolution: CONTOUR_RESOLUTION,
    }
}

/// Settings of the Bernstein fits of the benchmark obstacles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BpSettings {
    /// Basis functions per axis.
    pub n: usize,
    /// Half-width of the polynomial's box `[−h, h]²` (the Euclidean extension covers the rest
    /// of the domain).
    pub half_width: f64,
    /// Extra weight of samples at the surface (`α` of [`FitConfig`]).
    pub surface_weight: f64,
    /// Whether gradient samples enter the fit.
    pub use_gradients: bool,
}

impl Default for BpSettings {
    /// n = 8, box `[−0.7, 0.7]²`, `α = 100` over the band, gradients on: the setting that keeps
    /// the near-band error under 1 % of the size on all four obstacles (decision 0006).
    fn default() -> Self {
        Self {
            n: 8,
            half_width: 0.7,
            surface_weight: 100.0,
            use_gradients: true,
        }
    }
}

impl BpSettings {
    /// The fit config.
    pub fn config(&self) -> FitConfig<2> {
        let h = self.half_width;
        let mut c = FitConfig::new(self.n, Vector2::new(-h, -h), Vector2::new(h, h));
        c.surface_band = BAND_FRACTION * SIZE;
        c.surface_weight = self.surface_weight;
        c
    }

    /// The settings by name, for reports and cache keys.
    pub fn describe(&self) -> BTreeMap<String, String> {
        let c = self.config();
        [
            ("n", self.n.to_string()),
            ("half_width", self.half_width.to_string()),
            ("use_gradients", self.use_gradients.to_string()),
            ("ridge", c.ridge.to_string()),
            ("surface_weight", c.surface_weight.to_string()),
            ("surface_band", c.surface_band.to_string()),
            ("gradient_weight", c.gradient_weight.to_string()),
            ("solver", "householder QR (faer)".to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }
}

/// Fits a Bernstein field to the samples inside its box; returns the field, the number of
/// samples used and the fit's wall-clock seconds.
pub fn fit_bp(
    settings: &BpSettings,
    samples: &SdfSamples,
) -> Result<(BernsteinSdf<2>, usize, f64)> {
    let start = Instant::now();
    let config = settings.config();
    let inside: Vec<usize> = (0..samples.len())
        .filter(|&i| {
            let p = &samples.points[i];
            (0..2).all(|k| p[k] >= config.lower[k] && p[k] <= config.upper[k])
        })
        .collect();
    let pick = |v: &[Vector2<f64>]| -> Vec<Vector2<f64>> { inside.iter().map(|&i| v[i]).collect() };
    let points = pick(&samples.points);
    let gradients = pick(&samples.gradients);
    let values: Vec<f64> = inside.iter().map(|&i| samples.values[i]).collect();
    let gradients = settings.use_gradients.then_some(gradients.as_slice());
    let (field, _) = sdf_bp::fit(&config, &points, &values, gradients).context("Bernstein fit")?;
    Ok((field, points.len(), start.elapsed().as_secs_f64()))
}

/// Learned (red) against true (black) contours at `Γ ∈ {−0.2, −0.1, 0, 0.1, 0.2, 0.3}` (the zero
/// level thicker), as SVG.
pub fn contours_svg(
    path: &Path,
    title: &str,
    learned: &dyn DistanceField<2>,
    truth: &Shape2,
) -> Result<()> {
    let grid = Grid2 {
        resolution: 201,
        ..contour_grid()
    };
    let svg = reports::plot::contours_svg(
        title,
        learned,
        truth,
        &grid,
        &[-0.2, -0.1, 0.0, 0.1, 0.2, 0.3],
        None,
    )?;
    crate::files::write_atomic(path, svg.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

/// One Markdown row per report: obstacle, kind, fit time, errors in % of the obstacle size.
pub fn summary_markdown(reports: &[SdfFitReport]) -> String {
    let mut s = String::from(
        "| obstacle | kind | fit (s) | MAE (%) | band MAE (%) | band max (%) | Eikonal mean | \
         angle mean (°) | angle p95 (°) | Hausdorff (%) |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in reports {
        let v = &r.validation;
        let pct = |x: f64| format!("{:.3}", 100.0 * x / r.obstacle.size);
        s.push_str(&format!(
            "| {} | {} | {:.2} | {} | {} | {} | {:.4} | {:.2} | {:.2} | {} |\n",
            r.obstacle.kind.name(),
            r.kind,
            r.fit_seconds,
            pct(v.mae),
            pct(v.band_mae),
            pct(v.band_max_error),
            v.eikonal_mean,
            v.angle_mean_deg,
            v.angle_p95_deg,
            pct(v.hausdorff),
        ));
    }
    s
}

/// The canonical obstacle named `name`, with an error that lists the four choices.
pub fn obstacle(name: &str) -> Result<ObstacleKind> {
    ObstacleKind::parse(name)
        .ok_or_else(|| anyhow!("unknown obstacle `{name}` (circle, box, triangle or arc)"))
}

/// Training grid points per axis (400 × 400 = 160 000, as in the paper).
pub const GRID_PER_AXIS: usize = 400;

/// A key naming the fitted model: hash of the format, kind, settings and obstacle (its first
/// 16 hex digits, short enough for a directory name).
pub fn cache_key(
    kind: &str,
    settings: &BTreeMap<String, String>,
    obstacle: ObstacleKind,
) -> String {
    let key = crate::cache::KeyHasher::new(&format!(
        "{} v{} {kind} ",
        crate::sdf_file::FORMAT,
        crate::sdf_file::VERSION
    ))
    .text(&format!("{settings:?} {:?}", obstacle.description()))
    .hex();
    key[..16].to_string()
}

/// Settings of the network fits of the benchmark obstacles.
#[derive(Debug, Clone, PartialEq)]
pub struct MlpSettings {
    /// The training config: hourglass, softplus β = 100, the paper's loss weights except the
    /// tension term (0, decision 0007), 30 epochs (about 2.3 min on the 2-core machine).
    pub train: sdf_mlp::TrainConfig,
}

impl Default for MlpSettings {
    fn default() -> Self {
        Self {
            train: sdf_mlp::TrainConfig {
                band: BAND_FRACTION * SIZE,
                epochs: 30,
                loss_weights: [10.0, 0.1, 0.01, 0.0],
                ..sdf_mlp::TrainConfig::default()
            },
        }
    }
}

impl MlpSettings {
    /// The settings by name, for reports and cache keys.
    pub fn describe(&self) -> BTreeMap<String, String> {
        let t = &self.train;
        [
            ("hidden", format!("{:?}", t.hidden)),
            ("activation", format!("{:?}", t.activation)),
            ("epochs", t.epochs.to_string()),
            ("batch_size", t.batch_size.to_string()),
            (
                "learning_rate",
                format!("{} -> {} (cosine)", t.learning_rate, t.final_learning_rate),
            ),
            ("clamp", t.clamp.to_string()),
            ("loss_weights", format!("{:?}", t.loss_weights)),
            ("near_fraction", t.near_fraction.to_string()),
            ("band", t.band.to_string()),
            ("seed", t.seed.to_string()),
            ("dtype", format!("{:?}", t.dtype)),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }
}

/// Which learned field to fit, with its settings.
#[derive(Debug, Clone, PartialEq)]
pub enum SdfSpec {
    /// Bernstein polynomial.
    Bp(BpSettings),
    /// Hourglass network.
    Mlp(MlpSettings),
}

impl SdfSpec {
    /// `bp` or `mlp`.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Bp(_) => "bp",
            Self::Mlp(_) => "mlp",
        }
    }

    /// The settings by name.
    pub fn describe(&self) -> BTreeMap<String, String> {
        match self {
            Self::Bp(b) => b.describe(),
            Self::Mlp(m) => m.describe(),
        }
    }
}

/// Writes a fitted field's model files to `dir`, with the settings of `spec` and their cache
/// key as provenance.
pub fn save_fitted(
    dir: &Path,
    field: &scenario::avoid::FittedSdf,
    obstacle: ObstacleKind,
    spec: &SdfSpec,
) -> Result<()> {
    let mut provenance = spec.describe();
    let key = cache_key(spec.kind(), &provenance, obstacle);
    provenance.insert("cache_key".into(), key);
    let d = Some(obstacle.description());
    match field {
        scenario::avoid::FittedSdf::Bp(f) => {
            crate::sdf_file::save_bernstein(dir, f, d, provenance)?
        }
        scenario::avoid::FittedSdf::Mlp(f) => {
            crate::sdf_file::save_mlp(dir, f.weights(), d, provenance)?
        }
    }
    Ok(())
}

/// Fits (or loads from `cache_root/sdf/<obstacle>-<kind>-<key>/`) a learned field of a benchmark
/// obstacle and validates it; `progress(epoch, loss)` reports network training. The cached
/// directory holds the model files and `report.json`.
pub fn fit_or_load(
    obstacle: ObstacleKind,
    spec: &SdfSpec,
    cache_root: &Path,
    progress: impl FnMut(usize, f64),
) -> Result<(scenario::avoid::FittedSdf, SdfFitReport)> {
    let described = spec.describe();
    let kind = spec.kind();
    let key = cache_key(kind, &described, obstacle);
    let dir = cache_root
        .join("sdf")
        .join(format!("{}-{kind}-{key}", obstacle.name()));
    let look_up = |dir: &Path| {
        let (Ok((loaded, meta)), Ok(text)) = (
            crate::sdf_file::load(dir),
            std::fs::read_to_string(dir.join("report.json")),
        ) else {
            return crate::cache::Cached::Absent;
        };
        if meta.provenance.get("cache_key") != Some(&key) {
            return crate::cache::Cached::Absent;
        }
        let field = match loaded {
            crate::sdf_file::LoadedSdf::Bernstein2(f) => scenario::avoid::FittedSdf::Bp(f),
            crate::sdf_file::LoadedSdf::Mlp2(f) => scenario::avoid::FittedSdf::Mlp(f),
            _ => return crate::cache::Cached::Unreadable("not a 2-D field".into()),
        };
        match serde_json::from_str::<SdfFitReport>(&text) {
            Ok(report) => crate::cache::Cached::Hit((
                field,
                SdfFitReport {
                    cached: true,
                    ..report
                },
            )),
            Err(e) => crate::cache::Cached::Unreadable(format!("report.json: {e}")),
        }
    };
    let fit = |_: Option<&str>| -> Result<(scenario::avoid::FittedSdf, SdfFitReport)> {
        let truth = obstacle.shape();
        let samples = scenario::obstacles::training_grid(&truth, GRID_PER_AXIS);
        let (field, used, seconds, loss_curve) = match spec {
            SdfSpec::Bp(settings) => {
                let (f, used, seconds) = fit_bp(settings, &samples)?;
                (scenario::avoid::FittedSdf::Bp(f), used, seconds, Vec::new())
            }
            SdfSpec::Mlp(settings) => {
                let start = Instant::now();
                let (weights, report) = sdf_mlp::train(
                    &samples.points,
                    &samples.values,
                    &samples.gradients,
                    Vector2::zeros(),
                    SIZE,
                    &settings.train,
                    progress,
                )
                .context("training the network SDF")?;
                let seconds = start.elapsed().as_secs_f64();
                let f = sdf_mlp::MlpSdf::new(weights).context("trained weights")?;
                (
                    scenario::avoid::FittedSdf::Mlp(f),
                    samples.len(),
                    seconds,
                    report.loss_history,
                )
            }
        };
        let validation = validate(&field, &truth)?;
        let report = SdfFitReport {
            obstacle: obstacle.description(),
            kind: kind.into(),
            fit_seconds: seconds,
            cached: false,
            training_points: used,
            validation,
            settings: described,
            loss_curve,
        };
        Ok((field, report))
    };
    let store = |stage: &Path, (field, report): &(scenario::avoid::FittedSdf, SdfFitReport)| {
        save_fitted(stage, field, obstacle, spec)?;
        crate::files::write_atomic(
            &stage.join("report.json"),
            serde_json::to_string_pretty(report)?.as_bytes(),
        )
        .context("writing report.json")
    };
    let fetched = crate::cache::fit_or_load(&dir, "model.json", look_up, fit, store)?;
    Ok(fetched.value)
}

/// Held-out grid points per axis for the accuracy of a Hilbert map (offset from the training
/// grid, so no point is a training point).
pub const HM_TEST_PER_AXIS: usize = 201;

/// What the Hilbert map of one obstacle achieved (lengths in the obstacle's unit, size 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HilbertReport {
    /// The obstacle.
    pub obstacle: ObstacleKind,
    /// RBF centres.
    pub centres: usize,
    /// Labelled training points (occupied where the exact distance is negative).
    pub training_points: usize,
    /// Newton iterations of the fit, and whether it converged.
    pub iterations: usize,
    /// See `iterations`.
    pub converged: bool,
    /// Wall-clock seconds of the fit.
    pub fit_seconds: f64,
    /// Fraction of a held-out grid over the domain classified right (`p > ½` ⇔ inside).
    pub grid_accuracy: f64,
    /// The same on the seeded near-surface validation points (`|Γ| < 0.1`), the hard part.
    pub band_accuracy: f64,
    /// Hausdorff distance between the decision boundary `p = ½` and the true surface.
    pub hausdorff: f64,
}

/// Fits the Hilbert map of a benchmark obstacle ([`scenario::obstacles::fit_hilbert_map`])
/// and measures it: fit time, accuracy on a held-out grid and near the surface, the Hausdorff
/// distance of its decision boundary. Deterministic, ≈ 1 s: not cached.
pub fn fit_hilbert(obstacle: ObstacleKind) -> Result<(baselines::HilbertMap<2>, HilbertReport)> {
    let truth = obstacle.shape();
    let start = Instant::now();
    let (map, fit) = scenario::obstacles::fit_hilbert_map(obstacle)?;
    let fit_seconds = start.elapsed().as_secs_f64();
    let right = |pts: &[Vector2<f64>]| {
        let ok = pts
            .iter()
            .filter(|p| (map.occupancy(p) > 0.5) == (truth.distance(p) < 0.0))
            .count();
        ok as f64 / pts.len().max(1) as f64
    };
    let (lo, hi) = (Vector2::from(DOMAIN_LOWER), Vector2::from(DOMAIN_UPPER));
    let k = HM_TEST_PER_AXIS;
    let held_out: Vec<Vector2<f64>> = (0..k * k)
        .map(|i| {
            let t = Vector2::new((i % k) as f64 + 0.5, (i / k) as f64 + 0.5) / k as f64;
            lo + (hi - lo).component_mul(&t)
        })
        .collect();
    let near = validation_set(&truth, 0, VALIDATION_NEAR, VALIDATION_SEED);
    let report = HilbertReport {
        obstacle,
        centres: map.centres(),
        training_points: scenario::obstacles::HM_GRID_PER_AXIS.pow(2),
        iterations: fit.iterations,
        converged: fit.converged,
        fit_seconds,
        grid_accuracy: right(&held_out),
        band_accuracy: right(&near.points),
        hausdorff: zero_set_hausdorff(&map, &truth, &contour_grid())?,
    };
    Ok((map, report))
}
