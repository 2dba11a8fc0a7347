//! `cargo xtask scene`: scan the kitchen with the wrist camera and write what it saw.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use kinematics_panda::{Panda, RdfConfig, RobotMeshes};

use crate::progress::Progress;

/// Noise on or off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Noise {
    /// The D435-like noise model.
    On,
    /// Exact depths.
    Off,
}

/// Options of `cargo xtask scene`.
#[derive(Debug, Args)]
pub struct SceneArgs {
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// A scene description (docs/scene-format.md); default: the kitchen.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// The dishwasher door's angle (degrees; the kitchen's opens to 75).
    #[arg(long, default_value_t = 75.0)]
    pub door: f64,
    /// Views along the sweep.
    #[arg(long, default_value_t = 8)]
    pub poses: usize,
    /// The camera's noise model.
    #[arg(long, value_enum, default_value_t = Noise::On)]
    pub noise: Noise,
    /// Seed of the views' jitter and of the noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The robot filter's margin (cm).
    #[arg(long, default_value_t = 1.5)]
    pub margin_cm: f64,
    /// Decimation of the 848 × 480 depth image (4: 212 × 120).
    #[arg(long, default_value_t = 1)]
    pub decimation: usize,
    /// Bernstein basis functions per axis of the robot field (fitted once into the cache).
    #[arg(long, default_value_t = RdfConfig::default().n)]
    pub n: usize,
}

/// Runs the scan and writes `out/{scene.json, cloud.csv, scan.mcap, scene.svg, report.json}`.
pub fn run(args: &SceneArgs, cache: &Path) -> Result<()> {
    if args.poses == 0 {
        bail!("--poses must be at least 1");
    }
    if !(args.door.is_finite() && args.margin_cm.is_finite() && args.margin_cm >= 0.0) {
        bail!("--door and --margin-cm must be finite, the margin non-negative");
    }
    let scene = match &args.scene {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            formats::scene::parse_scene(&text).with_context(|| format!("in {}", path.display()))?
        }
        None => scene::Scene::from_spec(scene::kitchen::kitchen())?,
    };
    // A scene without a door is scanned at its defaults.
    let door = scene.body("door").map(|_| args.door.to_radians());
    let panda = Panda::new();
    let meshes = RobotMeshes::new(&panda).context("loading the vendored collision meshes")?;
    let bar = Progress::new(
        meshes.links().len() as u64,
        "robot field (cached after the first fit)",
        "links",
    );
    let config = RdfConfig {
        n: args.n,
        ..RdfConfig::default()
    };
    let (rdf, _) = experiments::panda::fit_or_load(&panda, &meshes, &config, cache, |done, _| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    let options = experiments::scan::ScanOptions {
        door,
        poses: args.poses,
        noise: args.noise == Noise::On,
        seed: args.seed,
        margin: args.margin_cm / 100.0,
        decimation: args.decimation,
    };
    let bar = Progress::new(args.poses as u64, "scanning", "views");
    let scanned = experiments::scan::scan(&scene, &rdf, &options, |done, _| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    experiments::scan::write_scan(&args.out, &scene, &scanned)?;
    let r = &scanned.report;
    let mean = |f: fn(&experiments::scan::FrameReport) -> f64| {
        r.frames.iter().map(f).sum::<f64>() / r.frames.len().max(1) as f64
    };
    println!(
        "{} of {} views, {} × {}: {} merged points (largest distance from the scene {:.2e} m)",
        r.views, args.poses, r.resolution[0], r.resolution[1], r.cloud_points, r.surface_error_max
    );
    println!(
        "per frame: render {:.1} ms, filter and merge {:.1} ms; k-d tree {:.2} ms, nearest point {:.2} µs",
        mean(|f| f.render_ms),
        mean(|f| f.filter_merge_ms),
        r.tree_ms,
        r.nearest_us
    );
    println!(
        "robot points: {}; kept at margin 0: {}, at {} cm: {}; points removed beyond the margin (by the exact distance): {}",
        r.robot_points, r.robot_kept[0], args.margin_cm, r.robot_kept[1], r.wrongly_removed
    );
    eprintln!(
        "wrote {}/{{scene.json, cloud.csv, scan.mcap, scene.svg, report.json}}",
        args.out.display()
    );
    Ok(())
}
