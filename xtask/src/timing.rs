//! `cargo xtask bench-timing`: the paper's timing tables (III, IV, VI, Fig. 13) measured under
//! one protocol (`eval::timing`), written as `timing.json` and `timing.md`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use diffeo_flow::FlowSolver;
use eval::avoid::{Method, SdfKind};
use eval::lasa::LasaDataset;
use eval::obstacles::ObstacleKind;
use eval::timing::{self, LasaPath, TimingCell};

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
    /// Skill training epochs (the skill is trained once and cached).
    #[arg(long, default_value_t = ncds::TrainConfig::default().epochs)]
    pub epochs: usize,
    /// Seed of the obstacle placement.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Model cache.
    #[arg(long, default_value = "data/cache")]
    pub cache: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "results/timing")]
    pub out: PathBuf,
}

fn kind(name: &str) -> Result<SdfKind> {
    Ok(match name.trim().to_ascii_lowercase().as_str() {
        "gp" => SdfKind::Gp,
        "bp" => SdfKind::Bp,
        "mlp" => SdfKind::Mlp,
        "hm" => SdfKind::Hm,
        other => bail!("--fields: unknown field kind {other:?} (gp, mlp, bp, hm)"),
    })
}

fn column(k: SdfKind) -> &'static str {
    match k {
        SdfKind::Gp => "GP",
        SdfKind::Mlp => "MLP",
        SdfKind::Bp => "BP",
        SdfKind::Hm => "HM",
    }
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
        let k = kind(f)?;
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
    let mut measured = Vec::with_capacity(rounds);
    let mut notes: Vec<String> = Vec::new();
    let mut states = 0;
    for round in 0..rounds {
        println!("round {} of {rounds}", round + 1);
        let mut cells = Vec::new();
        if wants("III") || wants("IV") {
            states = lasa_cells(
                &shape,
                &a,
                &kinds,
                passes,
                wants("III"),
                wants("IV"),
                &mut cells,
            )?;
        }
        if wants("VI") || wants("13") {
            robot_cells(
                &a,
                wants("VI"),
                wants("13"),
                (round == 0).then_some(&mut notes),
                &mut cells,
            )?;
        }
        measured.push(cells);
    }
    let mut cells = timing::combine_rounds(&measured)?;
    cells.sort_by_key(|c| c.column == "—");
    let mut md = page(&cells, &a, passes, rounds, states);
    md.push_str(&targets(&cells));
    if !notes.is_empty() {
        md.push_str(
            "\nNearest point first against the exact search (the same configurations):\n\n",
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
    print!("{}", timing::markdown(&cells));
    if !a.quick {
        let doc = root.join("docs/benchmarks/timing.md");
        crate::write(&doc, &md)?;
        println!("wrote {}", doc.display());
    }
    println!("wrote {}", a.out.display());
    Ok(())
}

/// Tables III and IV on `shape`.
fn lasa_cells(
    shape: &eval::lasa::Shape,
    a: &TimingArgs,
    kinds: &[SdfKind],
    passes: usize,
    iii: bool,
    iv: bool,
    cells: &mut Vec<TimingCell>,
) -> Result<usize> {
    let shape = shape.clone();
    let (skill, _, _) = crate::avoid::trained_skill(&shape, a.epochs, &a.cache)?;
    let mut learned = Vec::new();
    for &k in kinds {
        let (field, line) = crate::avoid::learned_field(ObstacleKind::Circle, k, &a.cache)?;
        println!("{line}");
        learned.push((k, field));
    }
    let states = timing::rollout_states(&shape, &skill, a.seed)
        .context("the rollout the LASA cells are timed on")?;
    println!(
        "timing on {} states of the SDC rollout past the first circle placement on {}, {passes} passes per cell, one thread",
        states.len(),
        shape.name
    );
    let step_rows: [(&str, Method, LasaPath); 7] = [
        ("SDC", Method::Sdc, LasaPath::Step),
        ("SDC, lean", Method::Sdc, LasaPath::LeanStep),
        ("SDDC", Method::Sddc, LasaPath::Step),
        ("DT", Method::Dt, LasaPath::Step),
        ("MM", Method::Mm, LasaPath::Step),
        ("ARPF", Method::Arpf, LasaPath::Step),
        ("NCDS alone", Method::Sdc, LasaPath::Skill),
    ];
    let solvers = [
        FlowSolver::Convex,
        FlowSolver::Euler { steps: 10 },
        FlowSolver::Rk4 { steps: 10 },
    ];
    let total =
        (usize::from(iii) * step_rows.len() + usize::from(iv) * 2 * solvers.len()) * kinds.len();
    let bar = crate::avoid::bar(total as u64, "cells".into(), "cells");
    for (k, field) in &learned {
        let col = column(*k);
        for (row, method, path) in step_rows.into_iter().filter(|_| iii) {
            bar.inc(1);
            if path == LasaPath::Skill && *k != SdfKind::Gp {
                continue;
            }
            let config =
                timing::cell_config(&shape, &skill, method, *k, FlowSolver::Convex, a.seed)?;
            let us = timing::lasa_cell_us(&shape, &skill, field, &config, &states, path, passes)
                .with_context(|| format!("{row} on {col}"))?;
            let paper = if path == LasaPath::Skill {
                Some(timing::PAPER_NCDS_MS)
            } else {
                timing::paper_table_iii(method, *k)
            };
            let column = if path == LasaPath::Skill { "—" } else { col };
            cells.push(TimingCell::new("III", row, column, us, paper));
        }
        for solver in solvers.into_iter().filter(|_| iv) {
            bar.inc(2);
            let label = timing::solver_label(solver);
            let config = timing::cell_config(&shape, &skill, Method::Sdc, *k, solver, a.seed)?;
            let flow = timing::lasa_cell_us(
                &shape,
                &skill,
                field,
                &config,
                &states,
                LasaPath::Flow,
                passes,
            )?;
            cells.push(TimingCell::new(
                "IV",
                &format!("flow, {label}"),
                col,
                flow,
                timing::paper_table_iv(solver, *k),
            ));
            let step = timing::lasa_cell_us(
                &shape,
                &skill,
                field,
                &config,
                &states,
                LasaPath::LeanStep,
                passes,
            )?;
            cells.push(TimingCell::new(
                "IV",
                &format!("SDC step (lean), {label}"),
                col,
                step,
                None,
            ));
        }
    }
    bar.finish_and_clear();
    Ok(states.len())
}

/// Table VI and Fig. 13: the Panda's lean SDC step against scene clouds, every point (the
/// exact pruned search) against nearest point first.
fn robot_cells(
    a: &TimingArgs,
    vi: bool,
    fig13: bool,
    mut notes: Option<&mut Vec<String>>,
    cells: &mut Vec<TimingCell>,
) -> Result<()> {
    let report_exactness = notes.is_some();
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
    let b = crate::avoid::bar(meshes.links().len() as u64, "robot field".into(), "links");
    let (rdf, report) = eval::panda::fit_or_load(&panda, &meshes, &config, &a.cache, |done, _| {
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
    let measure = |points: &[nalgebra::Point3<f64>],
                   solver: FlowSolver,
                   exact_configs: usize,
                   exact_passes: usize|
     -> Result<(f64, f64, Option<kinematics_panda::Exactness>)> {
        let cloud = NearestFirstCloud::new(&meshes, points.to_vec(), SURFACE_SAMPLES, a.seed)?;
        let nearest = NearestFirstDistance {
            panda: &panda,
            rdf: &rdf,
            cloud: &cloud,
        };
        let all = RobotCloudDistance {
            panda: &panda,
            rdf: &rdf,
            points,
        };
        let t_all = scene.sdc_step_us(all, solver, exact_configs, exact_passes)?;
        let t_near = scene.sdc_step_us(nearest, solver, scene.configurations.len(), passes)?;
        Ok((
            t_all,
            t_near,
            report_exactness.then(|| nearest.exactness(&scene.configurations)),
        ))
    };
    if vi {
        let points = scene.cloud(1000, a.seed);
        for solver in [
            FlowSolver::Convex,
            FlowSolver::Euler { steps: 10 },
            FlowSolver::Rk4 { steps: 10 },
        ] {
            let label = timing::solver_label(solver);
            let (all, near, e) = measure(&points, solver, scene.configurations.len(), passes)?;
            let paper = Some(timing::paper_table_vi(solver));
            cells.push(TimingCell::new(
                "VI",
                "RDF, every point (exact search)",
                &label,
                all,
                paper,
            ));
            cells.push(TimingCell::new(
                "VI",
                "RDF, nearest point first",
                &label,
                near,
                paper,
            ));
            if let (Some(e), Some(n)) = (e, notes.as_deref_mut()) {
                let line = format!(
                    "Table VI, {label}: nearest point first chose another point than the exact search at {} of {} configurations, Γ up to {:.1} mm larger",
                    e.other_point,
                    e.configurations,
                    1e3 * e.max_excess
                );
                println!("{line}");
                n.push(line);
            }
        }
    }
    if fig13 {
        let sizes: &[usize] = if a.quick {
            &[10, 100, 1000]
        } else {
            &[10, 100, 1000, 10_000, 100_000]
        };
        for &n in sizes {
            let points = scene.cloud(n, a.seed);
            // The exact search over 10⁴ points and more takes seconds a step: one
            // configuration, one pass.
            let (configs, exact_passes) = if n >= 10_000 {
                (1, 1)
            } else {
                (scene.configurations.len(), passes)
            };
            let (all, near, e) = measure(&points, FlowSolver::Convex, configs, exact_passes)?;
            let col = format!("{n} points");
            cells.push(TimingCell::new(
                "Fig13",
                "every point (exact search)",
                &col,
                all,
                None,
            ));
            cells.push(TimingCell::new(
                "Fig13",
                "nearest point first",
                &col,
                near,
                None,
            ));
            if let (Some(e), Some(lines)) = (e, notes.as_deref_mut()) {
                let line = format!(
                    "Fig. 13, {n} points: nearest point first chose another point at {} of {} configurations, Γ up to {:.1} mm larger",
                    e.other_point,
                    e.configurations,
                    1e3 * e.max_excess
                );
                println!("{line}");
                lines.push(line);
            }
        }
    }
    Ok(())
}

/// Surface samples per link for nearest point first.
const SURFACE_SAMPLES: usize = 16;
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
         (`cargo bench -p eval --bench step`, `-p ncds`, `-p diffeo-flow`, `-p kinematics-panda`)\n\
         stay the per-function source of truth; their baselines are in\n\
         [`avoid-sine.md`](avoid-sine.md) and [`ncds-lasa.md`](ncds-lasa.md).\n\n\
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
         3 passes per round (the exact search over 10⁴ points and more: one configuration, one\n\
         pass). *Every point* is the exact minimum of the robot field over the cloud (pruned\n\
         by rigorous bounds; the paper's GPU figure evaluates every point), *nearest point\n\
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
        timing::markdown(cells)
    )
}

/// Issue 9's targets against the measured cells: `(what, table, row, column, limit µs)`, and
/// RK4-10 against 5 × Convex for the lean SDC step.
fn targets(cells: &[TimingCell]) -> String {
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
    line(
        "Panda, SDC step, 1000 points, nearest point first ≤ 1 ms".into(),
        find("VI", "RDF, nearest point first", "Convex"),
        1000.0,
    );
    line(
        "Panda, SDC step, 100 000 points, nearest point first ≤ 5 ms".into(),
        find("Fig13", "nearest point first", "100000 points"),
        5000.0,
    );
    out
}
