//! `cargo xtask fit-cdf`: the Panda's configuration-space distance field, made (cached) and
//! measured against the reference on held-back pairs.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use cdf::{Cdf, CdfConfig, Estimate};
use kinematics_panda::{Panda, RobotHulls, RobotMeshes};

use crate::progress::Progress;

/// The command's settings.
#[derive(clap::Args, Debug, Clone)]
pub(crate) struct FitCdfArgs {
    /// Output directory: report.json and model/.
    #[arg(long)]
    pub out: PathBuf,
    /// Seeded starts projected per node and piece.
    #[arg(long, default_value_t = CdfConfig::default().starts)]
    pub starts: usize,
    /// Node spacing of the (r, z) grid (m).
    #[arg(long, default_value_t = CdfConfig::default().spacing)]
    pub spacing: f64,
    /// Seed of the data.
    #[arg(long, default_value_t = CdfConfig::default().seed)]
    pub seed: u64,
    /// Held-back pairs of a point and a configuration the field is measured on.
    #[arg(long, default_value_t = 400)]
    pub pairs: usize,
    /// How far along the tangent plane (rad) the trusted-plane estimate trusts it.
    #[arg(long, default_value_t = 0.5)]
    pub trust: f64,
}

/// Makes (or loads) the data, measures the field, writes `out/{report.json, model/}`.
pub(crate) fn fit_cdf(args: &FitCdfArgs, cache: &Path) -> Result<()> {
    let panda = Panda::new();
    let hulls = RobotHulls::new(&RobotMeshes::new(&panda).context("loading the meshes")?)
        .context("the links' hulls")?;
    let config = CdfConfig {
        starts: args.starts,
        spacing: args.spacing,
        seed: args.seed,
        ..CdfConfig::default()
    };
    experiments::files::check_output_dir(&args.out)
        .with_context(|| format!("the output directory {}", args.out.display()))?;
    let nodes = cdf::Grid::new(&config)?.len();
    let bar = Progress::new(nodes as u64, "touching configurations", "nodes");
    let (data, fit) = experiments::cdf::fit_or_load(&panda, &hulls, &config, cache, |done, _| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    experiments::cdf::save(&args.out.join("model"), &panda, &data, &fit.cache_key)?;
    // What a held object costs: the kitchen's plate in the hand, its sets alone.
    let mut holding = hulls.clone();
    holding.hold(kinematics_panda::held_plate(&panda)?)?;
    let start = std::time::Instant::now();
    let with_plate = data.holding(&panda, &holding, |_, _| {})?;
    let plate_seconds = start.elapsed().as_secs_f64();
    let plate_stored: usize = with_plate
        .nodes
        .iter()
        .map(|sets| sets.last().map_or(0, |s| s.len()))
        .sum();
    let point = Cdf::new(data)?;
    let seed = config.seed ^ 0x5eed;
    let measured: Vec<(String, experiments::cdf::CdfQuality)> = [
        ("point".to_string(), Estimate::Point),
        ("plane".to_string(), Estimate::Plane),
        (
            format!("trusted-{}", args.trust),
            Estimate::Trusted(args.trust),
        ),
    ]
    .into_iter()
    .map(|(name, estimate)| {
        let field = point.clone().with_estimate(estimate);
        (
            name,
            experiments::cdf::measure(&field, &panda, &hulls, args.pairs, seed),
        )
    })
    .collect();
    let report = serde_json::json!({
        "config": experiments::cdf::describe(&config),
        "trust": args.trust,
        "fit": fit,
        "plate": {"seconds": plate_seconds, "stored": plate_stored},
        "quality": measured.iter().cloned().collect::<std::collections::BTreeMap<_, _>>(),
    });
    crate::write(
        &args.out.join("report.json"),
        &serde_json::to_string_pretty(&report)?,
    )?;
    println!(
        "CDF data ({}): {} nodes, {} touching prefixes, {:.0} s",
        if fit.cached { "cached" } else { "made" },
        fit.nodes,
        fit.total,
        fit.seconds
    );
    println!(
        "holding the plate: its {plate_stored} touching prefixes made, the hand's re-checked, in {plate_seconds:.1} s"
    );
    for (name, q) in &measured {
        println!(
            "{name}: {} pairs ({} with a reference, {} unknown to the field): near (< 0.3 rad) MAE {:.3} rad, p95 {:.3}, bias {:+.3} over {}; far MAE {:.3}, p95 {:.3}, bias {:+.3} over {}; |∇Γ| − 1 mean {:.3}, p95 {:.3}; q − Γ∇Γ within 1 cm of touching {:.0} %",
            q.pairs,
            q.with_reference,
            q.unknown,
            q.near.mae,
            q.near.p95,
            q.near.mean,
            q.near.count,
            q.far.mae,
            q.far.p95,
            q.far.mean,
            q.far.count,
            q.eikonal.0,
            q.eikonal.1,
            100.0 * q.lands_within_1cm
        );
    }
    eprintln!("wrote {}/{{report.json, model/}}", args.out.display());
    Ok(())
}
