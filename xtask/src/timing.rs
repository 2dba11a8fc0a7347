//! `cargo xtask bench-timing`: the paper's timing tables (III, IV, VI, Fig. 13) measured under
//! one protocol (`experiments::timing`), written as `timing.json` and `timing.md`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use diffeo_flow::FlowSolver;
use experiments::lasa::LasaDataset;
use experiments::timing::{self, LasaPath};
use fields::simd::Isa;
use reports::timing::TimingCell;
use scenario::avoid::{Method, SdfKind};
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
    #[command(flatten)]
    pub cache: crate::CacheDir,
    /// Output directory.
    #[arg(long, default_value = "results/timing")]
    pub out: PathBuf,
}

fn column(k: SdfKind) -> &'static str {
    match k {
        SdfKind::Gp => "GP",
        SdfKind::Mlp => "MLP",
        SdfKind::Bp => "BP",
        SdfKind::Hm => "HM",
    }
}

/// One cache level's size as the kernel reports it (`/sys/devices/system/cpu/cpu0/cache`),
/// e.g. "2048K"; `None` where it cannot be read.
fn cache_size(index: usize) -> Option<String> {
    let dir = format!("/sys/devices/system/cpu/cpu0/cache/index{index}");
    let size = std::fs::read_to_string(format!("{dir}/size")).ok()?;
    Some(size.trim().to_string())
}

/// This machine's CPU model (from /proc/cpuinfo), or "unknown CPU".
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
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
    let mut recorded = Recorded::default();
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
    let mut md = page(&cells, &a, passes, rounds, states);
    md.push_str(&targets(&cells, &recorded, shape.name, a.epochs));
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

/// Measures the cells `once` lists `rounds` times, one round after the other, and appends
/// each cell's median over the rounds.
fn in_rounds(
    rounds: usize,
    cells: &mut Vec<TimingCell>,
    mut once: impl FnMut() -> Result<Vec<TimingCell>>,
) -> Result<()> {
    let measured = (0..rounds).map(|_| once()).collect::<Result<Vec<_>>>()?;
    cells.extend(reports::timing::combine_rounds(&measured)?);
    Ok(())
}

/// How long the models the cells use took to build, as recorded when they were built (they
/// are usually loaded from the cache): issue 9's training and fitting targets.
#[derive(Default)]
struct Recorded {
    /// The skill's training (1000 epochs by default).
    train_seconds: Option<f64>,
    /// The MLP fit of the circle.
    mlp_fit_seconds: Option<f64>,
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
) -> Result<(usize, Vec<CostRow>, Recorded)> {
    let mut recorded = Recorded::default();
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
    let step_rows: [(&str, Method, LasaPath); 6] = [
        ("SDC", Method::Sdc, LasaPath::Step),
        ("SDC, lean", Method::Sdc, LasaPath::LeanStep),
        ("SDDC", Method::Sddc, LasaPath::Step),
        ("DT", Method::Dt, LasaPath::Step),
        ("MM", Method::Mm, LasaPath::Step),
        ("ARPF", Method::Arpf, LasaPath::Step),
    ];
    let solvers = [
        FlowSolver::Convex,
        FlowSolver::Euler { steps: 10 },
        FlowSolver::Rk4 { steps: 10 },
    ];
    // The fitted fields whose arithmetic is counted, with their names in the cost rows.
    let counted: Vec<(&str, &scenario::avoid::CanonicalSdf)> = [
        (SdfKind::Mlp, "MLP"),
        (SdfKind::Bp, "BP"),
        (SdfKind::Hm, "HM"),
    ]
    .into_iter()
    .filter_map(|(kind, name)| {
        let field = learned.iter().find(|(k, _)| *k == kind)?;
        Some((name, &field.1))
    })
    .collect();
    let mut cost_paths: Vec<(
        String,
        timing::CostPath,
        Option<&scenario::avoid::CanonicalSdf>,
    )> = Vec::new();
    if a.skill == scenario::skill::SkillKind::Ncds {
        cost_paths.push(("NCDS velocity".into(), timing::CostPath::NcdsVelocity, None));
        cost_paths.push((
            "NCDS velocity and Jacobian".into(),
            timing::CostPath::NcdsVelocityJacobian,
            None,
        ));
    }
    for &(name, field) in &counted {
        cost_paths.push((
            format!("{name} SDF: value, gradient"),
            timing::CostPath::SdfGradient,
            Some(field),
        ));
        cost_paths.push((
            format!("{name} SDF: value, gradient, Hessian"),
            timing::CostPath::SdfHessian,
            Some(field),
        ));
    }
    if !iii {
        cost_paths.clear();
    }
    let per_round = usize::from(iii) * (step_rows.len() * learned.len() + 1 + cost_paths.len())
        + usize::from(iv) * 2 * solvers.len() * learned.len();
    let bar = crate::progress::Progress::new((rounds * per_round) as u64, "cells", "cells");
    let cell = |field: &scenario::avoid::CanonicalSdf,
                method: Method,
                kind: SdfKind,
                solver: FlowSolver,
                path: LasaPath| {
        bar.inc(1);
        let config = timing::cell_config(&placement, method, kind, solver);
        timing::lasa_cell_us(shape, &skill, field, &config, &states, path, passes)
            .with_context(|| format!("{method:?} {path:?} on {}", column(kind)))
    };
    in_rounds(rounds, cells, || {
        let mut round = Vec::with_capacity(per_round);
        for (k, field) in &learned {
            let col = column(*k);
            for (row, method, path) in step_rows.into_iter().filter(|_| iii) {
                let us = cell(field, method, *k, FlowSolver::Convex, path)?;
                let paper = reports::timing::paper_table_iii(method, *k);
                round.push(TimingCell::new("III", row, col, us, paper));
            }
            for solver in solvers.into_iter().filter(|_| iv) {
                let label = reports::timing::solver_label(solver);
                let flow = cell(field, Method::Sdc, *k, solver, LasaPath::Flow)?;
                let paper = Some(reports::timing::paper_table_iv(solver, *k));
                round.push(TimingCell::new(
                    "IV",
                    &format!("flow, {label}"),
                    col,
                    flow,
                    paper,
                ));
                let step = cell(field, Method::Sdc, *k, solver, LasaPath::LeanStep)?;
                let row = format!("SDC step (lean), {label}");
                round.push(TimingCell::new("IV", &row, col, step, None));
            }
        }
        if let Some((k, field)) = learned.first().filter(|_| iii) {
            // The skill alone does not depend on the field: one cell, in its own column.
            let us = cell(field, Method::Sdc, *k, FlowSolver::Convex, LasaPath::Skill)?;
            let paper = Some(reports::timing::PAPER_NCDS_MS);
            let row = match a.skill {
                scenario::skill::SkillKind::Ncds => "NCDS alone",
                scenario::skill::SkillKind::Flow => "flow skill alone",
            };
            round.push(TimingCell::new("III", row, "—", us, paper));
        }
        for (row, path, field) in &cost_paths {
            let field = field
                .or(learned.first().map(|(_, f)| f))
                .context("no field")?;
            bar.inc(1);
            let us = timing::cost_path_us(shape, &skill, field, &states, *path, passes)
                .with_context(|| format!("cost model: {row}"))?;
            round.push(TimingCell::new("cost", row, "µs", us, None));
        }
        Ok(round)
    })?;
    bar.finish_and_clear();
    let mut costs = Vec::new();
    let own = |row: &str| ("cost", row.to_string(), "µs".to_string());
    if let (true, scenario::skill::Skill::Ncds(skill)) = (iii, &skill) {
        let ncds_bytes =
            timing::layer_bytes(skill.weights().layers.iter().map(|l| (l.rows, l.cols)));
        costs.push(CostRow {
            label: "NCDS velocity (D = 2, 2 × 100, 8 nodes)".into(),
            cell: own("NCDS velocity"),
            flops: skill.flops_velocity(),
            at_least: false,
            weight_bytes: ncds_bytes,
        });
        costs.push(CostRow {
            label: "NCDS velocity and Jacobian".into(),
            cell: own("NCDS velocity and Jacobian"),
            flops: skill.flops_velocity_and_jacobian(),
            at_least: false,
            weight_bytes: ncds_bytes,
        });
    }
    for &(name, field) in &counted {
        let (plain, hess) = (
            timing::sdf_flops(field, false).with_context(|| format!("{name} count"))?,
            timing::sdf_flops(field, true).with_context(|| format!("{name} count"))?,
        );
        let bytes = timing::sdf_weight_bytes(field).with_context(|| format!("{name} weights"))?;
        if iii {
            costs.push(CostRow {
                label: format!("{name} SDF: value, gradient"),
                cell: own(&format!("{name} SDF: value, gradient")),
                flops: plain,
                at_least: false,
                weight_bytes: bytes,
            });
            costs.push(CostRow {
                label: format!("{name} SDF: value, gradient, Hessian (one jet)"),
                cell: own(&format!("{name} SDF: value, gradient, Hessian")),
                flops: hess,
                at_least: false,
                weight_bytes: bytes,
            });
        }
        if iv {
            for (solver, jets) in [("Convex", 1), ("Euler-10", 10), ("RK4-10", 40)] {
                costs.push(CostRow {
                    label: format!(
                        "{name} flow ψ, J_ψ, {solver} ({jets} jet{})",
                        if jets == 1 { "" } else { "s" }
                    ),
                    cell: ("IV", format!("flow, {solver}"), name.into()),
                    flops: hess * jets,
                    at_least: true,
                    weight_bytes: bytes,
                });
            }
        }
    }
    Ok((states.len(), costs, recorded))
}

/// Table VI and Fig. 13: the Panda's lean SDC step against scene clouds, every point (the
/// exact pruned search) against nearest point first. Clouds, trees and the comparison with
/// the exact search are prepared once; the steps are measured in rounds. Returns one line per
/// cloud size on how often nearest point first picked another point than the exact search,
/// and the cost rows of the exact search at [`COUNTED_CLOUD`] points (its cell is timed on its
/// own, beside the steps).
fn robot_cells(
    a: &TimingArgs,
    rounds: usize,
    vi: bool,
    fig13: bool,
    cells: &mut Vec<TimingCell>,
) -> Result<(Vec<String>, Vec<CostRow>)> {
    use kinematics_panda::{
        NearestFirstCloud, NearestFirstDistance, Panda, RdfConfig, RobotCloudDistance, RobotMeshes,
    };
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
    let scene = timing::RobotScene::new(&panda, &meshes, &rdf, 4)?;
    let passes = a.passes.unwrap_or(if a.quick { 1 } else { 3 });
    let solvers = [
        FlowSolver::Convex,
        FlowSolver::Euler { steps: 10 },
        FlowSolver::Rk4 { steps: 10 },
    ];
    // (table, cloud size, solver): Table VI at 1000 points per solver, Fig. 13 per size.
    let mut cases: Vec<(&str, usize, FlowSolver)> = Vec::new();
    if vi {
        cases.extend(solvers.map(|s| ("VI", 1000, s)));
    }
    if fig13 {
        let sizes: &[usize] = if a.quick {
            &[10, 100, 1000]
        } else {
            &[10, 100, 1000, 10_000, 100_000]
        };
        cases.extend(sizes.iter().map(|&n| ("Fig13", n, FlowSolver::Convex)));
    }
    let mut sizes: Vec<usize> = cases.iter().map(|c| c.1).collect();
    sizes.sort_unstable();
    sizes.dedup();
    let mut clouds = Vec::with_capacity(sizes.len());
    let mut notes = Vec::with_capacity(sizes.len());
    for &n in &sizes {
        let cloud =
            NearestFirstCloud::new(&meshes, scene.cloud(n, a.seed), SURFACE_SAMPLES, a.seed)?;
        let e = NearestFirstDistance {
            panda: &panda,
            rdf: &rdf,
            cloud: &cloud,
        }
        .exactness(&scene.configurations);
        let line = format!(
            "{n} points: nearest point first chose another point than the exact search at {} of {} configurations, Γ up to {:.1} mm larger",
            e.other_point,
            e.configurations,
            1e3 * e.max_excess
        );
        println!("{line}");
        notes.push(line);
        clouds.push((n, cloud));
    }
    // The exact search's counted work at the configurations its steps are timed at.
    let poses: Vec<_> = scene
        .configurations
        .iter()
        .map(|q| panda.forward_kinematics(q))
        .collect();
    let mut costs = Vec::new();
    let counted_row = format!("Panda exact cloud search, {COUNTED_CLOUD} points");
    if let Some((_, cloud)) = clouds.iter().find(|c| c.0 == COUNTED_CLOUD) {
        let works: Vec<kinematics_panda::CloudWork> = poses
            .iter()
            .map(|p| {
                rdf.cloud_query_counted(&panda, p, cloud.points())
                    .map(|w| w.2)
                    .context("a search of a non-empty cloud")
            })
            .collect::<Result<_>>()?;
        let mean = |f: &dyn Fn(&kinematics_panda::CloudWork) -> u64| {
            works.iter().map(f).sum::<u64>() as f64 / works.len() as f64
        };
        let evaluations = mean(&|w| w.link_evaluations());
        let line = format!(
            "{COUNTED_CLOUD} points, exact search: {:.2} link fields evaluated per point (of {}) after the bounds, {:.0} FLOP per search (mean over the {} configurations)",
            evaluations / (COUNTED_CLOUD as f64 + 1.0),
            rdf.links().len(),
            mean(&|w| w.arithmetic),
            works.len()
        );
        println!("{line}");
        notes.push(line);
        let n = rdf.links().first().map_or(0, |l| l.field.n());
        costs.push(CostRow {
            label: format!("{counted_row} (RDF n = {n}, ≥: fields counted in their boxes)"),
            cell: ("cost", counted_row.clone(), "µs".into()),
            flops: fields::FlopCount::arithmetic(mean(&|w| w.arithmetic).round() as u64),
            at_least: true,
            weight_bytes: rdf
                .links()
                .iter()
                .map(|l| 8 * l.field.weights().len())
                .sum(),
        });
    }
    in_rounds(rounds, cells, || {
        let mut round = Vec::with_capacity(2 * cases.len() + 1);
        if let Some((_, cloud)) = clouds.iter().find(|c| c.0 == COUNTED_CLOUD) {
            let us = timing::median_pass_us(&poses, passes, |p| {
                std::hint::black_box(rdf.cloud_query(
                    &panda,
                    p,
                    std::hint::black_box(cloud.points()),
                ));
            })?;
            round.push(TimingCell::new("cost", &counted_row, "µs", us, None));
        }
        for &(table, n, solver) in &cases {
            let cloud = &clouds
                .iter()
                .find(|c| c.0 == n)
                .context("a prepared cloud")?
                .1;
            let nearest = NearestFirstDistance {
                panda: &panda,
                rdf: &rdf,
                cloud,
            };
            let all = RobotCloudDistance {
                panda: &panda,
                rdf: &rdf,
                points: cloud.points(),
                parallel: false,
            };
            // Every configuration, every pass: the exact search over 10⁵ points takes a few
            // milliseconds a step since its cell bounds (decision 0010, amended).
            let (configs, exact_passes) = (scene.configurations.len(), passes);
            let t_all = scene.sdc_step_us(all, solver, configs, exact_passes)?;
            let t_near = scene.sdc_step_us(nearest, solver, scene.configurations.len(), passes)?;
            let (col, paper, rows) = if table == "VI" {
                (
                    reports::timing::solver_label(solver),
                    Some(reports::timing::paper_table_vi(solver)),
                    [
                        "RDF, every point (exact search)",
                        "RDF, nearest point first",
                    ],
                )
            } else {
                (
                    format!("{n} points"),
                    None,
                    ["every point (exact search)", "nearest point first"],
                )
            };
            round.push(TimingCell::new(table, rows[0], &col, t_all, paper));
            round.push(TimingCell::new(table, rows[1], &col, t_near, paper));
            if table == "Fig13" && n >= 1000 {
                // The batch path: the same exact search over blocks of the cloud on every core.
                let par = RobotCloudDistance {
                    parallel: true,
                    ..all
                };
                let t_par = scene.sdc_step_us(par, solver, configs, exact_passes)?;
                let row = format!(
                    "every point, {} threads (`cloud_query_par`)",
                    rayon::current_num_threads()
                );
                round.push(TimingCell::new(table, &row, &col, t_par, paper));
            }
        }
        Ok(round)
    })?;
    Ok((notes, costs))
}

/// Surface samples per link for nearest point first.
const SURFACE_SAMPLES: usize = 16;

/// The cloud size whose exact search the cost model counts (Table VI's).
const COUNTED_CLOUD: usize = 1000;
fn page(
    cells: &[TimingCell],
    a: &TimingArgs,
    passes: usize,
    rounds: usize,
    states: usize,
) -> String {
    let shape = a.shape.as_str();
    format!(
        "# Benchmarks: time per step against the paper\n\n\
         Generated by `cargo xtask bench-timing{}` (release build) on {} (this machine: 2 cores;\n\
         the paper: i5-12600K + RTX A2000). Every cell is the median over {rounds} rounds (every\n\
         cell once per round, so a burst of interference spoils one round, not one cell) of the\n\
         median over {passes} passes of the mean time per call on one thread; a pass calls the path once on each of the {states}\n\
         states of the SDC rollout past the benchmark's first circle placement on {shape} (the\n\
         same states for every cell). Cells read `ours (paper, ×paper/ours)`. Criterion benches\n\
         (`cargo bench -p experiments --bench step`, `-p ncds`, `-p diffeo-flow`, `-p kinematics-panda`)\n\
         stay the per-function source of truth; their baselines, and how to compare against\n\
         them, are in [`criterion.md`](criterion.md).\n\n\
         Rows: *SDC* is the step the benchmark executes (it also evaluates the skill at the\n\
         state for the log and the metrics), *SDC, lean* the step a control loop runs\n\
         (`ControllerConfig::base_at_state` off: the skill only at ψ(y)); the baselines' steps\n\
         are one explicit Euler step of their field with the same fallbacks. Table IV's flow\n\
         rows compute ψ(y) *and* J_ψ(y) in one forward-sensitivity pass (the paper times the\n\
         Jacobian separately, 0.4–1.0 ms GP, 0.5–1.4 ms MLP, 1.5–5.7 ms BP, on top of the flow\n\
         figure compared here).\n\n\
         The Panda (Table VI, Fig. 13): one lean SDC step (7-D NCDS of the default size,\n\
         untrained: the cost does not depend on the weights; barrier s_grad 0.05 m, t_save\n\
         0.02 m) at 4 configurations on a joint-space line from the ready pose, against seeded\n\
         scene points in front of the robot that keep 5 cm from it (exact mesh distance);\n\
         3 passes per round. *Every point* is the exact minimum of the robot field over the\n\
         cloud (pruned by rigorous bounds: each link's bounding sphere, then de Casteljau cell\n\
         minima; the paper's GPU figure evaluates every point), *nearest point\n\
         first* evaluates the field at the cloud point nearest to 16 surface samples per link\n\
         (k-d tree, `kiddo`): an approximation that never reports less than the exact minimum;\n\
         how often it picks another point is printed by the command. The paper's Table VI\n\
         figures are for its RDF with 1000 points.\n{}",
        if a.fields.join(",") == "gp,mlp,bp,hm" {
            String::new()
        } else {
            format!(" --fields {}", a.fields.join(","))
        },
        cpu_model(),
        reports::timing::markdown(
            &cells
                .iter()
                .filter(|c| c.table != "cost")
                .cloned()
                .collect::<Vec<_>>()
        )
    )
}

/// Issue 9's targets against the measured cells: `(what, table, row, column, limit µs)`,
/// RK4-10 against 5 × Convex for the lean SDC step, and the recorded build times.
fn targets(cells: &[TimingCell], recorded: &Recorded, shape: &str, epochs: usize) -> String {
    let find = |t: &str, r: &str, c: &str| {
        cells
            .iter()
            .find(|x| x.table == t && x.row == r && x.column == c)
            .map(|x| x.ours_us)
    };
    let mut out =
        String::from("\n### Targets (issue 9)\n\n| target | measured | met |\n|---|---|---|\n");
    let mut line = |what: String, ours: Option<f64>, limit: f64| {
        if let Some(v) = ours {
            out.push_str(&format!(
                "| {what} | {v:.1} µs | {} |\n",
                if v <= limit { "yes" } else { "**no**" }
            ));
        }
    };
    for (col, limit) in [("GP", 20.0), ("MLP", 50.0), ("BP", 50.0)] {
        for row in ["SDC, lean", "SDDC"] {
            line(
                format!("LASA, one {row} step, {col}, Convex ≤ {limit:.0} µs"),
                find("III", row, col),
                limit,
            );
        }
    }
    for col in ["GP", "MLP", "BP"] {
        let convex = find("IV", "SDC step (lean), Convex", col);
        let rk4 = find("IV", "SDC step (lean), RK4-10", col);
        if let (Some(c), Some(r)) = (convex, rk4) {
            line(
                format!(
                    "LASA, SDC step with RK4-10 ≤ 5 × Convex ({:.1} µs), {col}",
                    5.0 * c
                ),
                Some(r),
                5.0 * c,
            );
        }
    }
    // Issue 9's Panda targets name nearest point first; the exact search is held to the same
    // limits (it has become fast enough to meet them too).
    for (what, table, row, column, limit) in [
        (
            "Panda, SDC step, 1000 points, nearest point first ≤ 1 ms",
            "VI",
            "RDF, nearest point first",
            "Convex",
            1000.0,
        ),
        (
            "Panda, SDC step, 100 000 points, nearest point first ≤ 5 ms",
            "Fig13",
            "nearest point first",
            "100000 points",
            5000.0,
        ),
        (
            "Panda, SDC step, 1000 points, exact search (same limit)",
            "VI",
            "RDF, every point (exact search)",
            "Convex",
            1000.0,
        ),
        (
            "Panda, SDC step, 100 000 points, exact search (same limit)",
            "Fig13",
            "every point (exact search)",
            "100000 points",
            5000.0,
        ),
    ] {
        line(what.into(), find(table, row, column), limit);
    }
    if let Some(par) = cells.iter().find(|c| {
        c.table == "Fig13" && c.row.contains("`cloud_query_par`") && c.column == "100000 points"
    }) {
        line(
            format!(
                "Panda, SDC step, 100 000 points, exact search, {} (same limit)",
                par.row
            ),
            Some(par.ours_us),
            5000.0,
        );
    }
    let mut built = |what: String, seconds: Option<f64>, limit: f64| {
        if let Some(s) = seconds {
            out.push_str(&format!(
                "| {what} | {s:.0} s (recorded when it was built) | {} |\n",
                if s <= limit { "yes" } else { "**no**" }
            ));
        }
    };
    built(
        format!("NCDS training of {shape}, {epochs} epochs, ≤ 2 min"),
        recorded.train_seconds,
        120.0,
    );
    built(
        "MLP SDF of one 2-D obstacle (the circle) ≤ 3 min".into(),
        recorded.mlp_fit_seconds,
        180.0,
    );
    out
}
