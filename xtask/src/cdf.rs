//! `cargo xtask fit-cdf`: the Panda's configuration-space distance field, made (cached) and
//! measured against the reference on held-back pairs.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use cdf::{Cdf, CdfConfig, DistillConfig, Estimate};
use kinematics_panda::{Panda, RobotHulls, RobotMeshes};

use crate::progress::Progress;

/// The command's settings.
#[derive(clap::Args, Debug, Clone)]
pub(crate) struct FitCdfArgs {
    /// Output directory: report.json, model/ (the data), network/ (the distilled field) and
    /// levels.svg, levels-zero.svg (its level sets at one point over joints 2 and 4).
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
    /// Samples the network is distilled from (0: no network).
    #[arg(long, default_value_t = DistillConfig::default().samples)]
    pub samples: usize,
    /// Training epochs of the network.
    #[arg(long, default_value_t = DistillConfig::default().train.epochs)]
    pub epochs: usize,
    /// Hidden widths of the network, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = DistillConfig::default().train.hidden)]
    pub hidden: Vec<usize>,
    /// The teacher's estimate: `point`, `plane` or `trusted` (the trusted plane, `--trust`).
    #[arg(long, default_value = "trusted")]
    pub teacher: String,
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
    let start = std::time::Instant::now();
    let held = experiments::cdf::held_back(&panda, &hulls, args.pairs, seed);
    let reference_seconds = start.elapsed().as_secs_f64();
    let estimates = [
        ("point".to_string(), Estimate::Point),
        ("plane".to_string(), Estimate::Plane),
        (
            format!("trusted-{}", args.trust),
            Estimate::Trusted(args.trust),
        ),
    ];
    let mut measured: Vec<(String, experiments::cdf::CdfQuality)> = estimates
        .iter()
        .map(|(name, estimate)| {
            let field = point.clone().with_estimate(*estimate);
            (
                name.clone(),
                experiments::cdf::measure(&field, &panda, &hulls, &held, args.pairs),
            )
        })
        .collect();
    let mut network = None;
    if args.samples > 0 {
        let teacher = match args.teacher.as_str() {
            "point" => Estimate::Point,
            "plane" => Estimate::Plane,
            "trusted" => Estimate::Trusted(args.trust),
            other => anyhow::bail!("--teacher {other}: expected point, plane or trusted"),
        };
        let defaults = DistillConfig::default();
        let distill = DistillConfig {
            samples: args.samples,
            train: sdf_mlp::TrainConfig {
                epochs: args.epochs,
                hidden: args.hidden.clone(),
                ..defaults.train.clone()
            },
            ..defaults
        };
        let bar = Progress::new(args.epochs as u64, "distilling the network", "epochs");
        let (net, net_fit) = experiments::cdf::distill_or_load(
            &point.clone().with_estimate(teacher),
            &fit.cache_key,
            &panda,
            &hulls,
            &distill,
            cache,
            |epoch, loss| {
                bar.set_position(epoch as u64 + 1);
                bar.set_message(format!("loss {loss:.4}"));
            },
        )?;
        bar.finish_and_clear();
        experiments::sdf_file::save_mlp(
            &args.out.join("network"),
            net.weights(),
            None,
            experiments::cdf::describe_distill(&distill, teacher),
        )?;
        // The level sets for one point in front of the robot over the shoulder and the elbow.
        experiments::cdf::level_sets_svg(
            &args.out,
            "levels",
            &point.clone().with_estimate(teacher),
            &net,
            &panda,
            &hulls,
            &nalgebra::Point3::new(0.45, 0.1, 0.35),
            &experiments::panda::ready(),
            (1, 3),
        )?;
        let quality = experiments::cdf::measure(&net, &panda, &hulls, &held, args.pairs);
        measured.push(("network".into(), quality));
        network = Some((
            net_fit,
            experiments::cdf::describe_distill(&distill, teacher),
        ));
    }
    let report = serde_json::json!({
        "config": experiments::cdf::describe(&config),
        "trust": args.trust,
        "fit": fit,
        "plate": {"seconds": plate_seconds, "stored": plate_stored},
        "reference_seconds": reference_seconds,
        "network": network.as_ref().map(|(fit, settings)| serde_json::json!({"fit": fit, "settings": settings})),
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
    if let Some((f, _)) = &network {
        println!(
            "network ({}): {} samples ({} near the touching set, {} inside), labelled in {:.1} s, trained in {:.0} s, final loss {:.4}",
            if f.cached { "cached" } else { "distilled" },
            f.samples,
            f.near_samples,
            f.inside_samples,
            f.label_seconds,
            f.train_seconds,
            f.loss_history.last().copied().unwrap_or(f64::NAN)
        );
    }
    for (name, q) in &measured {
        println!(
            "{name}: {} pairs ({} with a reference, {} unknown to the field): near (< 0.3 rad) MAE {:.3} rad, p95 {:.3}, bias {:+.3} over {}; far MAE {:.3}, p95 {:.3}, bias {:+.3} over {}; |∇Γ| − 1 mean {:.3}, p95 {:.3}; q − Γ∇Γ within 1 cm of touching {:.0} %{}",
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
            100.0 * q.lands_within_1cm,
            q.sign_agrees.map_or(String::new(), |s| format!(
                "; sign agrees {:.1} %",
                100.0 * s
            ))
        );
    }
    eprintln!(
        "wrote {}/{{report.json, model/, network/, levels.svg, levels-zero.svg}}",
        args.out.display()
    );
    Ok(())
}

/// The stored sets `fit-cdf` makes by default, read with the trusted plane at 0.5 rad, from
/// the cache or made into it, with the data's cache key.
pub(crate) fn default_stored(
    panda: &Panda,
    hulls: &RobotHulls,
    cache: &Path,
) -> Result<(Cdf, String)> {
    let config = CdfConfig::default();
    let bar = Progress::new(
        cdf::Grid::new(&config)?.len() as u64,
        "CDF touching configurations (cached after the first time)",
        "nodes",
    );
    let (data, fit) = experiments::cdf::fit_or_load(panda, hulls, &config, cache, |done, _| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    Ok((
        Cdf::new(data)?.with_estimate(Estimate::Trusted(0.5)),
        fit.cache_key,
    ))
}

/// The network `fit-cdf` distils by default from `stored` (whose data have the key
/// `data_key`), from the cache or distilled into it (minutes).
pub(crate) fn default_net(
    stored: &Cdf,
    data_key: &str,
    panda: &Panda,
    hulls: &RobotHulls,
    cache: &Path,
) -> Result<cdf::CdfNet> {
    distilled_net(
        stored,
        data_key,
        panda,
        hulls,
        &DistillConfig::default(),
        cache,
        "CDF network",
    )
}

/// The network distilled by `distill` from `stored` (whose data have the key `data_key`;
/// `hulls` the robot they were made for), from the cache or distilled into it, with a
/// progress bar named `what`.
pub(crate) fn distilled_net(
    stored: &Cdf,
    data_key: &str,
    panda: &Panda,
    hulls: &RobotHulls,
    distill: &DistillConfig,
    cache: &Path,
    what: &str,
) -> Result<cdf::CdfNet> {
    let bar = Progress::new(
        distill.train.epochs as u64,
        format!("{what} (cached after the first time)"),
        "epochs",
    );
    let (net, _) = experiments::cdf::distill_or_load(
        stored,
        data_key,
        panda,
        hulls,
        distill,
        cache,
        |epoch, _| bar.set_position(epoch as u64 + 1),
    )?;
    bar.finish_and_clear();
    Ok(net)
}

/// Answers `input` (configurations and points) with the configuration-space distance field:
/// `field` is `cdf` ([`default_stored`]) or `cdf-net` ([`default_net`]).
pub(crate) fn panda_query(field: &str, cache: &Path, input: &Path, output: &Path) -> Result<()> {
    if !["cdf", "cdf-net"].contains(&field) {
        anyhow::bail!("--field {field}: expected rdf, cdf or cdf-net");
    }
    let (panda, query, meshes) = crate::panda::read_query(input)?;
    let hulls = RobotHulls::new(&meshes).context("the links' hulls")?;
    let (stored, key) = default_stored(&panda, &hulls, cache)?;
    let answer = match field {
        "cdf" => experiments::cdf::answer_query(&stored, &panda, &meshes, &hulls, &query),
        "cdf-net" => {
            let net = default_net(&stored, &key, &panda, &hulls, cache)?;
            experiments::cdf::answer_query(&net, &panda, &meshes, &hulls, &query)
        }
        _ => unreachable!("the field was checked above"),
    };
    crate::write(output, &serde_json::to_string_pretty(&answer)?)?;
    eprintln!(
        "wrote {} ({} configurations × {} points, field {field})",
        output.display(),
        query.configs.len(),
        query.points.len()
    );
    Ok(())
}
