//! `cargo xtask train-skill`: learn LASA skills as flow skills or NCDS, reproduce, audit,
//! plot, and summarise (decision 0018).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use experiments::lasa::LasaDataset;
use fields::{Vector, VectorField};
use formats::lasa::SHAPES;
use nalgebra::{Const, DimMin};
use scenario::skill::{EvalConfig, ModelReport, Skill, SkillData, SkillKind};

use crate::progress::Progress;
use crate::write;

/// The flow skill's training settings on the command line.
#[derive(clap::Args, Clone, Debug)]
pub(crate) struct FlowArgs {
    /// Optimiser steps (full batches).
    #[arg(long, default_value_t = skill_flow::TrainConfig::default().steps)]
    pub steps: usize,
    /// Coupling layers.
    #[arg(long, default_value_t = skill_flow::Architecture::default().layers)]
    pub layers: usize,
    /// Hidden units per conditioner.
    #[arg(long, default_value_t = skill_flow::Architecture::default().hidden)]
    pub hidden: usize,
    /// Bound of the log-scales.
    #[arg(long, default_value_t = skill_flow::Architecture::default().s_max)]
    pub s_max: f64,
    /// Initial learning rate (cosine decay to 1e-4).
    #[arg(long, default_value_t = skill_flow::TrainConfig::default().learning_rate)]
    pub lr: f64,
    /// Weight of the time-free path loss.
    #[arg(long, default_value_t = skill_flow::TrainConfig::default().path_weight)]
    pub path_weight: f64,
    /// Samples before a demonstration first reaches this fraction of its peak speed, and after
    /// it last does, are left out of the velocity loss.
    #[arg(long, default_value_t = skill_flow::TrainConfig::default().slow_fraction)]
    pub slow: f64,
    /// Weight of the time-to-goal loss (0: off).
    #[arg(long, default_value_t = skill_flow::TrainConfig::default().time_weight)]
    pub time_weight: f64,
    /// Weight of the state-space path loss (0: off).
    #[arg(long, default_value_t = skill_flow::TrainConfig::default().state_path_weight)]
    pub state_path_weight: f64,
    /// Samples per demonstration.
    #[arg(long, default_value_t = skill_flow::TrainConfig::default().samples_per_demo)]
    pub samples_per_demo: usize,
    /// Standard deviation of the conditioners' first-layer weights at initialisation.
    #[arg(long, default_value_t = skill_flow::Architecture::default().feature_scale)]
    pub feature_scale: f64,
    /// Seed of masks and initial weights.
    #[arg(long, default_value_t = 0)]
    pub flow_seed: u64,
}

impl FlowArgs {
    pub(crate) fn config(&self) -> skill_flow::TrainConfig {
        skill_flow::TrainConfig {
            arch: skill_flow::Architecture {
                layers: self.layers,
                hidden: self.hidden,
                s_max: self.s_max,
                feature_scale: self.feature_scale,
                ..Default::default()
            },
            steps: self.steps,
            learning_rate: self.lr,
            path_weight: self.path_weight,
            slow_fraction: self.slow,
            time_weight: self.time_weight,
            state_path_weight: self.state_path_weight,
            samples_per_demo: self.samples_per_demo,
            seed: self.flow_seed,
            ..Default::default()
        }
    }
}

/// The arguments of `train-skill`.
#[derive(clap::Args, Clone, Debug)]
pub(crate) struct TrainSkillArgs {
    /// `flow` (contractive by construction) or `ncds` (the paper's model).
    #[arg(long, value_enum, default_value_t = SkillKind::Flow)]
    pub model: SkillKind,
    /// Shape name (case-insensitive), `all` for the 30 shapes, or shapes joined by `+` side
    /// by side (LASA-4D: `Sine+Angle`; LASA-8D: four shapes); or `dishwasher:<skill>` (a
    /// dishwasher skill learned in joint space from its script's demonstrations, into
    /// DIR/dishwasher/<skill>/; `dishwasher:all` for the six).
    #[arg(long)]
    pub shape: String,
    #[command(flatten)]
    pub flow: FlowArgs,
    /// NCDS training epochs (paper: 1000).
    #[arg(long, default_value_t = ncds::TrainConfig::default().epochs)]
    pub epochs: usize,
    /// Output directory: DIR/<shape>/{model.json, model.safetensors, report.json,
    /// reproductions.csv, field.svg}, and DIR/summary.{md,json} for several shapes.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub cache: crate::CacheDir,
    /// A summary.json of another run (train-skill or train-ncds) whose mean DTW per shape
    /// summary.md shows beside this run's, e.g. docs/benchmarks/ncds-lasa/summary.json.
    #[arg(long)]
    pub compare: Option<PathBuf>,
}

/// Copies `model.safetensors` then `model.json` from `from` to `to` (tensors first: the
/// metadata names the cache key, so a crash in between leaves no model that claims it).
pub(crate) fn copy_model_files(from: &Path, to: &Path) -> Result<()> {
    for name in ["model.safetensors", "model.json"] {
        let bytes = std::fs::read(from.join(name))
            .map_err(|e| anyhow::anyhow!("reading {}: {e}", from.join(name).display()))?;
        experiments::files::write_atomic(&to.join(name), &bytes)
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", to.join(name).display()))?;
    }
    Ok(())
}

/// The flow skill of `data`, trained once into `cache/skill-flow` (with a progress bar) or
/// loaded from there: the skill, its provenance, its directory and whether it was cached.
pub(crate) fn trained_flow<const D: usize>(
    data: &SkillData,
    config: &skill_flow::TrainConfig,
    cache: &Path,
) -> Result<(
    skill_flow::FlowSkill<D>,
    BTreeMap<String, String>,
    PathBuf,
    bool,
)>
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    let key = experiments::skill_model::flow_cache_key(data, config);
    let dir = cache
        .join("skill-flow")
        .join(format!("{}-{}", data.name, &key[..16]));
    let b = Progress::new(config.steps as u64, format!("flow {}", data.name), "steps");
    let (weights, prov, hit) =
        experiments::skill_model::train_or_load_flow(data, config, &dir, &mut |s, l| {
            b.set_position(s as u64 + 1);
            b.set_message(format!("loss {l:.3e}"));
        })?;
    b.finish_and_clear();
    if !hit {
        warn_if_replaced(&prov, &dir);
    }
    Ok((skill_flow::FlowSkill::<D>::new(&weights)?, prov, dir, hit))
}

/// Says so on stderr when the model just trained replaced a cached one under the same key
/// that could not be read.
pub(crate) fn warn_if_replaced(prov: &BTreeMap<String, String>, dir: &Path) {
    if let Some(why) = prov.get(experiments::skill_model::REPLACED_UNREADABLE) {
        eprintln!(
            "warning: the cached model in {} could not be read ({why}); retrained it",
            dir.display()
        );
    }
}

/// A field of dimension `D = 2` seen as a `VectorField<2>` (for the figure).
struct Plane<'a, const D: usize, F>(&'a F);

impl<const D: usize, F: VectorField<D>> VectorField<2> for Plane<'_, D, F> {
    fn velocity(&self, x: &Vector<2>) -> Result<Vector<2>, fields::FieldError> {
        let v = self.0.velocity(&Vector::<D>::from_fn(|i, _| x[i]))?;
        Ok(Vector::<2>::new(v[0], v[1]))
    }
}

fn run_one<const D: usize>(
    data: &SkillData,
    shapes: &[formats::lasa::Shape],
    args: &TrainSkillArgs,
    cache: &Path,
) -> Result<ModelReport>
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    let dir = args.out.join(&data.name);
    std::fs::create_dir_all(&dir)?;
    let (skill, prov, hit) = match args.model {
        SkillKind::Flow => {
            let (s, prov, model_dir, hit) = trained_flow::<D>(data, &args.flow.config(), cache)?;
            copy_model_files(&model_dir, &dir)?;
            (Skill::Flow(s), prov, hit)
        }
        SkillKind::Ncds => {
            let (model_dir, hit) = match shapes {
                // The NCDS as avoid and bench-lasa train it (same cache), read back at
                // dimension D.
                [shape] if D == 2 => {
                    let (_, dir, hit) = trained_skill(shape, SkillKind::Ncds, args.epochs, cache)?;
                    (dir, hit)
                }
                // A skill that is not a LASA shape (a dishwasher skill in joint space).
                [] => {
                    let (_, dir, hit) = trained_ncds(data, args.epochs, cache)?;
                    (dir, hit)
                }
                _ => bail!(
                    "train-skill --model ncds trains LASA shapes one at a time (2-D), or a dishwasher skill"
                ),
            };
            let (w, meta) = experiments::model_file::load(&model_dir)?;
            copy_model_files(&model_dir, &dir)?;
            (Skill::Ncds(ncds::Ncds::<D>::new(&w)?), meta.provenance, hit)
        }
    };
    let (report, rollouts) = scenario::skill::evaluate::<D>(
        data,
        &skill,
        &EvalConfig::default(),
        &prov,
        hit,
        &experiments::WallClock::start(),
    )?;
    write(
        &dir.join("report.json"),
        &serde_json::to_string_pretty(&report)?,
    )?;
    write(
        &dir.join("reproductions.csv"),
        &reports::skill::reproductions_csv(&rollouts),
    )?;
    if D == 2 {
        let (lo, hi, size) = data.bounds();
        let ext = scenario::skill::Extent {
            lo: [lo[0], lo[1]],
            hi: [hi[0], hi[1]],
            size,
        };
        let demos: Vec<&fields::Trajectory> = data.demos.iter().collect();
        crate::write(
            &dir.join("field.svg"),
            &reports::plot::field_svg(
                &format!(
                    "{} skill {}: field (gray), demos (black), reproductions (blue)",
                    args.model_name(),
                    data.name
                ),
                &Plane::<D, _>(&skill),
                &ext,
                &demos,
                &rollouts,
            )?,
        )?;
    }
    println!(
        "{:<16} {} {} | repro {:.2} % (spread {:.2} %) end {:.3} % | own metric: {:.1} % violating, excess {:.1e} 1/s; identity: {:.1} % ≥ 0 | pair ratio {:.4}, overshoot ≤ {:.1} | {:.1} s",
        data.name,
        args.model_name(),
        if report.cache_hit {
            "cached "
        } else {
            "trained"
        },
        100.0 * report.mean_dtw_fraction,
        100.0 * report.spread_fraction,
        100.0 * report.max_end_fraction,
        100.0 * report.audit.grid_fraction_violating,
        report.audit.grid_max_excess,
        100.0 * report.audit.identity_metric_grid_fraction_violating,
        report.audit.pair_metric_max_ratio,
        report.audit.overshoot_bound,
        report.train_seconds,
    );
    Ok(report)
}

impl TrainSkillArgs {
    fn model_name(&self) -> &'static str {
        self.model.name()
    }
}

/// Runs `train-skill`.
pub(crate) fn run(lasa: &LasaDataset, args: TrainSkillArgs, root: &Path) -> Result<()> {
    let cache = root.join(&args.cache.dir);
    // Read the comparison first: a bad file is an error before any training.
    let compare = match &args.compare {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()))?;
            Some(
                reports::skill::comparison_from_json(&text)
                    .map_err(|e| anyhow::anyhow!("{}: {e:#}", path.display()))?,
            )
        }
        None => None,
    };
    if let Some(which) = args.shape.strip_prefix("dishwasher:") {
        return run_dishwasher(which, &args, root, &cache, compare.as_ref());
    }
    let groups: Vec<Vec<&str>> = if args.shape.eq_ignore_ascii_case("all") {
        SHAPES.iter().map(|s| vec![*s]).collect()
    } else {
        vec![
            args.shape
                .split('+')
                .map(formats::lasa::resolve_name)
                .collect::<Result<_, _>>()?,
        ]
    };
    let mut reports = Vec::new();
    for names in &groups {
        let shapes = names
            .iter()
            .map(|n| lasa.load(n))
            .collect::<Result<Vec<_>, _>>()?;
        let data = if shapes.len() == 1 {
            SkillData::from_shape(&shapes[0])
        } else {
            SkillData::side_by_side(&shapes)?
        };
        let report = match data.dim() {
            2 => run_one::<2>(&data, &shapes, &args, &cache)?,
            4 => run_one::<4>(&data, &shapes, &args, &cache)?,
            6 => run_one::<6>(&data, &shapes, &args, &cache)?,
            8 => run_one::<8>(&data, &shapes, &args, &cache)?,
            d => bail!(
                "{} shapes side by side give dimension {d}: use 1 to 4",
                names.len()
            ),
        };
        reports.push(report);
    }
    if reports.len() > 1 {
        let md = reports::skill::reports_markdown(&reports, compare.as_ref());
        write(&args.out.join("summary.md"), &md)?;
        write(
            &args.out.join("summary.json"),
            &serde_json::to_string_pretty(&reports)?,
        )?;
        print!("{md}");
    }
    Ok(())
}

/// `train-skill --shape dishwasher:<skill>`: the skill learned in joint space (7-D) from the
/// demonstrations of its script (`data/dishwasher/skills/<skill>.json`; `all` for the six).
fn run_dishwasher(
    which: &str,
    args: &TrainSkillArgs,
    root: &Path,
    cache: &Path,
    compare: Option<&(String, BTreeMap<String, f64>)>,
) -> Result<()> {
    let panda = kinematics_panda::Panda::new();
    let hulls = kinematics_panda::RobotHulls::new(&kinematics_panda::RobotMeshes::new(&panda)?)?;
    let scene = scene::Scene::from_spec(scene::kitchen::kitchen())?;
    let skills = experiments::dishwasher::demonstrate_named(
        &root.join(experiments::dishwasher::SKILLS_DIR),
        which,
        &panda,
        &hulls,
        &scene,
    )?;
    let (mut reports, mut failed) = (Vec::new(), Vec::new());
    for s in &skills {
        let data = experiments::dishwasher::skill_data(s)?;
        let mut args = args.clone();
        // One directory per skill, without the `dishwasher:` prefix.
        args.out = args.out.join("dishwasher");
        let data_dir = SkillData {
            name: s.file.clone(),
            ..data
        };
        // A skill whose model fails (a rollout that blows up) is reported, and the others
        // still run; the command fails at the end.
        match run_one::<7>(&data_dir, &[], &args, cache) {
            Ok(report) => reports.push(report),
            Err(e) => {
                eprintln!("{} {}: failed: {e:#}", s.file, args.model_name());
                failed.push(format!("{}: {e:#}", s.file));
            }
        }
    }
    if reports.len() > 1 {
        let md = reports::skill::reports_markdown(&reports, compare);
        write(&args.out.join("dishwasher").join("summary.md"), &md)?;
        write(
            &args.out.join("dishwasher").join("summary.json"),
            &serde_json::to_string_pretty(&reports)?,
        )?;
        print!("{md}");
    }
    if !failed.is_empty() {
        bail!(
            "{} of {} skills failed:\n{}",
            failed.len(),
            skills.len(),
            failed.join("\n")
        );
    }
    Ok(())
}

/// The NCDS of `data` (any dimension) with the default settings and `epochs`, trained once
/// into `cache/ncds` (with a progress bar) or loaded from there: its weights, its directory
/// and whether it came from the cache. A LASA shape's data give its usual cache entry.
pub(crate) fn trained_ncds(
    data: &SkillData,
    epochs: usize,
    cache: &Path,
) -> Result<(ncds::NcdsWeights, PathBuf, bool)> {
    let train = ncds::TrainConfig {
        epochs,
        ..Default::default()
    };
    let key = experiments::skill::data_cache_key(data, &train);
    let dir = cache.join("ncds").join(format!("{}-{key}", data.name));
    let b = Progress::new(epochs as u64, format!("skill {}", data.name), "epochs");
    let (weights, prov, hit) =
        experiments::skill::train_or_load_data(data, &train, &dir, &mut |e, l| {
            b.set_position(e as u64 + 1);
            b.set_message(format!("loss {l:.3e}"));
        })?;
    b.finish_and_clear();
    if !hit {
        warn_if_replaced(&prov, &dir);
    }
    Ok((weights, dir, hit))
}

/// The shape's skill of kind `model` with the default training settings (and `epochs` for
/// the NCDS), trained once into `cache/ncds` or `cache/skill-flow` (with a progress bar) or
/// loaded from there: the model, its directory and whether it came from the cache.
pub(crate) fn trained_skill(
    shape: &formats::lasa::Shape,
    model: SkillKind,
    epochs: usize,
    cache: &Path,
) -> Result<(scenario::skill::Skill<2>, std::path::PathBuf, bool)> {
    use scenario::skill::Skill;
    if model == SkillKind::Flow {
        let data = scenario::skill::SkillData::from_shape(shape);
        let (s, _, dir, hit) =
            trained_flow::<2>(&data, &skill_flow::TrainConfig::default(), cache)?;
        return Ok((Skill::Flow(s), dir, hit));
    }
    let (weights, dir, hit) = trained_ncds(
        &scenario::skill::SkillData::from_shape(shape),
        epochs,
        cache,
    )?;
    Ok((Skill::Ncds(ncds::Ncds::<2>::new(&weights)?), dir, hit))
}
