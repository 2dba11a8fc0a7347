//! `cargo xtask bench-timing`: the paper's timing tables (III, IV, VI, Fig. 13) measured under
//! one protocol (`experiments::timing`), written as `timing.json` and `timing.md`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use experiments::lasa::LasaDataset;
use experiments::timing;
use fields::simd::Isa;
use reports::timing::TimingCell;
use scenario::avoid::SdfKind;
use scenario::obstacles::ObstacleKind;

use reports::cost_model::{CacheSizes, CostRow, cost_model};

/// Options of `bench-timing`.
#[derive(clap::Args)]
pub struct TimingArgs {
    /// Fewer passes per cell (a smoke run; its figures are noisier) and no docs page.
    #[arg(long)]
    pub quick: bool,
    /// Distance field kinds of the LASA tables (gp, mlp, bp, hm). An MLP fit takes ≈ 2.5 min
    /// the first time (cached).
    #[arg(long, value_delimiter = ',', default_value = "gp,mlp,bp,hm")]
    pub fields: Vec<String>,
    /// Tables to measure: III, IV (LASA), VI, 13 (Panda; the robot field is fitted once, ≈ 3 min,
    /// and cached).
    #[arg(long, value_delimiter = ',', default_value = "III,IV,VI,13")]
    pub tables: Vec<String>,
    /// The LASA shape the steps run on.
    #[arg(long, default_value = "Sine")]
    pub shape: String,
    /// Passes over the rollout's states per cell and round (default 7, --quick 3; the robot's
    /// cells 3, --quick 1).
    #[arg(long)]
    pub passes: Option<usize>,
    /// Rounds: every cell is measured once per round, rounds one after the other, and the cell
    /// is the median of its rounds (default 3, --quick 1).
    #[arg(long)]
    pub rounds: Option<usize>,
    /// Skill training epochs (NCDS; the skill is trained once and cached).
    #[arg(long, default_value_t = ncds::TrainConfig::default().epochs)]
    pub epochs: usize,
    /// The skill the LASA cells bend: `ncds` (the paper's tables time it; the cost model's
    /// NCDS rows need it) or `flow`.
    #[arg(long, value_enum, default_value_t = scenario::skill::SkillKind::Ncds)]
    pub skill: scenario::skill::SkillKind,
    /// Seed of the obstacle placement.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also time the configuration-space distance field in Table VI and Fig. 13: its
    /// distilled network (every point and nearest point first) and its stored sets (every
    /// point, up to 1000 points). The data and the network are made once (≈ 7 min, as
    /// `fit-cdf` makes them) and cached.
    #[arg(long)]
    pub cdf: bool,
    #[command(flatten)]
    pub cache: crate::CacheDir,
    /// Output directory.
    #[arg(long, default_value = "results/timing")]
    pub out: PathBuf,
}

/// One cache level's size as the kernel reports it (`/sys/devices/system/cpu/cpu0/cache`),
/// e.g. "2048K"; `None` where it cannot be read.
fn cache_size(index: usize) -> Option<String> {
    let dir = format!("/sys/devices/system/cpu/cpu0/cache/index{index}");
    let size = std::fs::read_to_string(format!("{dir}/size")).ok()?;
    Some(size.trim().to_string())
}

/// Runs the command; `root` is the workspace (for the docs page).
pub fn run(data: &LasaDataset, a: TimingArgs, root: &Path) -> Result<()> {
    let passes = a.passes.unwrap_or(if a.quick { 3 } else { 7 });
    if passes == 0 {
        bail!("--passes must be at least 1");
    }
    let rounds = a.rounds.unwrap_or(if a.quick { 1 } else { 3 });
    if rounds == 0 {
        bail!("--rounds must be at least 1");
    }
    let mut kinds = Vec::new();
    for f in &a.fields {
        let k = crate::bench::kind(f)?;
        if !kinds.contains(&k) {
            kinds.push(k);
        }
    }
    let mut tables = Vec::new();
    for t in &a.tables {
        let t = t.trim().to_ascii_uppercase();
        let t = if t == "FIG13" { "13".to_string() } else { t };
        if !["III", "IV", "VI", "13"].contains(&t.as_str()) {
            bail!("--tables: unknown table {t:?} (III, IV, VI, 13)");
        }
        tables.push(t);
    }
    let wants = |t: &str| tables.iter().any(|x| x == t);
    let shape = data.load(&a.shape)?;
    let mut cells = Vec::new();
    let mut states = 0;
    let mut costs = Vec::new();
    let mut recorded = reports::timing::Recorded::default();
    if wants("III") || wants("IV") {
        (states, costs, recorded) = lasa_cells(
            &shape,
            &a,
            &kinds,
            (passes, rounds),
            wants("III"),
            wants("IV"),
            &mut cells,
        )?;
    }
    let mut notes = Vec::new();
    if wants("VI") || wants("13") {
        let robot_costs;
        (notes, robot_costs) = robot_cells(&a, rounds, wants("VI"), wants("13"), &mut cells)?;
        costs.extend(robot_costs);
    }
    let mut md = reports::timing::page(
        &cells,
        &reports::timing::PageRun {
            fields_flag: format!(
                "{}{}",
                if a.fields.join(",") == "gp,mlp,bp,hm" {
                    String::new()
                } else {
                    format!(" --fields {}", a.fields.join(","))
                },
                if a.cdf { " --cdf" } else { "" }
            ),
            cpu: crate::cpu_model(),
            passes,
            rounds,
            states,
            shape: shape.name.to_string(),
            cdf: a.cdf,
        },
    );
    md.push_str(&reports::timing::targets(
        &cells, &recorded, shape.name, a.epochs,
    ));
    if !costs.is_empty() {
        let peaks: Vec<(Isa, f64)> = Isa::ALL
            .into_iter()
            .filter(|&isa| isa >= Isa::X86V3 && isa.supported())
            .map(|isa| (isa, timing::fma_peak_gflops_at(isa)))
            .collect();
        md.push_str(&cost_model(
            &cells,
            &costs,
            Isa::current(),
            &peaks,
            &CacheSizes {
                l1_data: cache_size(0),
                l2: cache_size(2),
            },
        ));
    }
    if !notes.is_empty() {
        md.push_str(
            "\nThe exact search's work, and nearest point first against it (the same \
             configurations):\n\n",
        );
        for line in &notes {
            md.push_str(&format!("- {line}\n"));
        }
    }
    crate::write(
        &a.out.join("timing.json"),
        &serde_json::to_string_pretty(&cells)?,
    )?;
    crate::write(&a.out.join("timing.md"), &md)?;
    print!("{}", reports::timing::markdown(&cells));
    if !a.quick {
        let doc = root.join("docs/benchmarks/timing.md");
        crate::write(&doc, &md)?;
        println!("wrote {}", doc.display());
    }
    println!("wrote {}", a.out.display());
    Ok(())
}

/// Tables III and IV on `shape` (skill, fields and states prepared once, then measured in
/// rounds), with the cost model's own cells when Table III runs; returns how many states the
/// cells are timed on and the cost model's rows.
fn lasa_cells(
    shape: &formats::lasa::Shape,
    a: &TimingArgs,
    kinds: &[SdfKind],
    (passes, rounds): (usize, usize),
    iii: bool,
    iv: bool,
    cells: &mut Vec<TimingCell>,
) -> Result<(usize, Vec<CostRow>, reports::timing::Recorded)> {
    let mut recorded = reports::timing::Recorded::default();
    let (skill, skill_dir, _) =
        crate::train_skill::trained_skill(shape, a.skill, a.epochs, &a.cache.dir)?;
    let provenance = match a.skill {
        scenario::skill::SkillKind::Ncds => {
            experiments::model_file::load_meta(&skill_dir).map(|m| m.provenance)
        }
        scenario::skill::SkillKind::Flow => {
            experiments::flow_file::load_meta(&skill_dir).map(|m| m.provenance)
        }
    };
    recorded.train_seconds = provenance
        .ok()
        .and_then(|p| p.get("train_seconds")?.parse().ok());
    let mut learned = Vec::new();
    for &k in kinds {
        let (field, line, seconds) =
            crate::avoid::learned_field(ObstacleKind::Circle, k, &a.cache.dir)?;
        println!("{line}");
        if k == SdfKind::Mlp {
            recorded.mlp_fit_seconds = seconds;
        }
        learned.push((k, field));
    }
    let placement = timing::first_circle_placement(shape, &skill, a.seed)?;
    let states = timing::rollout_states(shape, &skill, &placement)
        .context("the rollout the LASA cells are timed on")?;
    println!(
        "timing on {} states of the SDC rollout past the first circle placement on {}, {rounds} rounds of {passes} passes per cell, one thread",
        states.len(),
        shape.name
    );
    let mut progress_bar = None;
    let (measured, costs) = timing::measure_lasa_cells(
        &timing::LasaCells {
            shape,
            skill: &skill,
            learned: &learned,
            placement: &placement,
            states: &states,
            passes,
            rounds,
            table_iii: iii,
            table_iv: iv,
        },
        &mut |done, total| {
            progress_bar
                .get_or_insert_with(|| crate::progress::Progress::new(total, "cells", "cells"))
                .set_position(done);
        },
    )?;
    if let Some(bar) = progress_bar {
        bar.finish_and_clear();
    }
    cells.extend(measured);
    Ok((states.len(), costs, recorded))
}

/// Table VI and Fig. 13: the Panda's lean SDC step against scene clouds, every point (the
/// exact pruned search) against nearest point first. Clouds, trees and the comparison with
/// the exact search are prepared once; the steps are measured in rounds. Returns one line per
/// cloud size on how often nearest point first picked another point than the exact search,
/// and the cost rows of the exact search at [`timing::COUNTED_CLOUD`] points (its cell is timed on its
/// own, beside the steps).
fn robot_cells(
    a: &TimingArgs,
    rounds: usize,
    vi: bool,
    fig13: bool,
    cells: &mut Vec<TimingCell>,
) -> Result<(Vec<String>, Vec<CostRow>)> {
    use kinematics_panda::{Panda, RdfConfig, RobotMeshes};
    let panda = Panda::new();
    let meshes = RobotMeshes::new(&panda).context("loading the vendored collision meshes")?;
    let config = if a.quick {
        RdfConfig {
            near_samples: 2_500,
            uniform_samples: 1_000,
            ..RdfConfig::default()
        }
    } else {
        RdfConfig::default()
    };
    let b = crate::progress::Progress::new(meshes.links().len() as u64, "robot field", "links");
    let (rdf, report) =
        experiments::panda::fit_or_load(&panda, &meshes, &config, &a.cache.dir, |done, _| {
            b.set_position(done as u64)
        })?;
    b.finish_and_clear();
    println!(
        "robot distance field n = {} ({})",
        report.n,
        if report.cached { "cached" } else { "fitted" }
    );
    let made = if a.cdf {
        Some(cdf_fields(&panda, &meshes, &a.cache.dir)?)
    } else {
        None
    };
    let (measured, notes, costs) = timing::measure_robot_cells(
        &timing::RobotCells {
            panda: &panda,
            meshes: &meshes,
            rdf: &rdf,
            quick: a.quick,
            passes: a.passes.unwrap_or(if a.quick { 1 } else { 3 }),
            rounds,
            table_vi: vi,
            fig13,
            seed: a.seed,
            cdf: made
                .as_ref()
                .map(|(stored, net, hulls)| timing::CdfFields { stored, net, hulls }),
        },
        &mut |line| println!("{line}"),
    )?;
    cells.extend(measured);
    Ok((notes, costs))
}

/// The configuration-space distance fields `fit-cdf` makes by default (the stored sets and
/// the network distilled from them), from the cache or made into it.
fn cdf_fields(
    panda: &kinematics_panda::Panda,
    meshes: &kinematics_panda::RobotMeshes,
    cache: &Path,
) -> Result<(cdf::Cdf, cdf::CdfNet, kinematics_panda::RobotHulls)> {
    let hulls = kinematics_panda::RobotHulls::new(meshes).context("the links' hulls")?;
    let (stored, key) = crate::cdf::default_stored(panda, &hulls, cache)?;
    let net = crate::cdf::default_net(&stored, &key, panda, &hulls, cache)?;
    Ok((stored, net, hulls))
}
