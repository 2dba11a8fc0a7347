//! `cargo xtask bench-lasa`: the paper's LASA study (docs/method.md §6) over every method and field.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use experiments::bench::{self, Shard};
use experiments::lasa::LasaDataset;
use scenario::avoid::{CanonicalSdf, Method, SdfKind, SolverKind};
use scenario::bench::{Job, TABLE_II, TableRow};
use scenario::obstacles::{ALL_OBSTACLES, ObstacleKind};
use scenario::skill::SkillKind;

/// Options of `bench-lasa`.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// Shapes (comma-separated, case-insensitive) or `all`.
    #[arg(long, value_delimiter = ',', default_value = "Sine")]
    pub shapes: Vec<String>,
    /// A small run: 4 placements per obstacle, no s_grad sweep.
    #[arg(long)]
    pub quick: bool,
    /// Placements per obstacle (default 40, --quick 4).
    #[arg(long)]
    pub placements: Option<usize>,
    /// Distance field kinds (gp, bp, mlp, hm; hm runs DT only, the original's setting).
    /// MLP fits take ≈ 2.5 min per obstacle the first time.
    #[arg(long, value_delimiter = ',', default_value = "gp,bp,hm")]
    pub fields: Vec<String>,
    /// Flow solvers (convex, euler, rk4; 10 steps): the six flow rows run on GP with each
    /// one besides Convex, for the solver table.
    #[arg(long, value_delimiter = ',', default_value = "convex")]
    pub solvers: Vec<String>,
    /// Run every N-th job from the I-th (1-based I/N), e.g. a job array's task; merge by
    /// putting the shards' runs/ together and running with --merge.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Only collect DIR/runs into results.json and tables.md.
    #[arg(long)]
    pub merge: bool,
    /// Also the two-circle scene (Fig. 14) on every shape; the multi-modal shapes
    /// (Multi_Models_1–4) always have it.
    #[arg(long)]
    pub two_circles: bool,
    /// Also the compact-support rows (SDDC_inv,support and SDC_inv,support; not in the
    /// paper) on every field kind but the Hilbert map.
    #[arg(long)]
    pub support_rows: bool,
    /// Seed of the placements.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Skill training epochs (NCDS).
    #[arg(long, default_value_t = ncds::TrainConfig::default().epochs)]
    pub epochs: usize,
    /// The skill model every method bends: `flow` (contractive by construction in its own
    /// metric and following its demonstrations; decision 0018) or `ncds` (the paper's).
    /// Recorded in OUT/skill.txt; a run into a directory of the other skill's runs is refused.
    #[arg(long, value_enum, default_value_t = scenario::skill::SkillKind::Flow)]
    pub skill: scenario::skill::SkillKind,
    #[command(flatten)]
    pub cache: crate::CacheDir,
    /// Output directory.
    #[arg(long, default_value = "results/bench-lasa")]
    pub out: PathBuf,
}

/// A distance field kind from its `--fields` name.
pub(crate) fn kind(name: &str) -> Result<SdfKind> {
    Ok(match name.trim().to_ascii_lowercase().as_str() {
        "gp" => SdfKind::Gp,
        "bp" => SdfKind::Bp,
        "mlp" => SdfKind::Mlp,
        "hm" => SdfKind::Hm,
        other => bail!("--fields: unknown field kind {other:?} (gp, bp, mlp, hm)"),
    })
}

/// The fields of every obstacle for the requested kinds (fitted or from the cache).
fn fields(
    kinds: &[SdfKind],
    cache: &std::path::Path,
) -> Result<BTreeMap<(ObstacleKind, SdfKind), CanonicalSdf>> {
    let mut out = BTreeMap::new();
    for obstacle in ALL_OBSTACLES {
        for &k in kinds {
            out.insert(
                (obstacle, k),
                crate::avoid::learned_field(obstacle, k, cache)?.0,
            );
        }
    }
    Ok(out)
}

/// The jobs of one shape: every Table II row over every requested field kind (DT alone over
/// the Hilbert map) and with `support_rows` the compact-support rows, the Table I gains for the SDT rows on GP,
/// all with the Convex flow; the other solvers' rows on GP; on two-circle placements the
/// Table II rows only.
pub fn plan(
    shape: &str,
    placements: &[scenario::bench::Placement],
    kinds: &[SdfKind],
    solvers: &[SolverKind],
    quick: bool,
    support_rows: bool,
) -> Vec<Job> {
    let mut jobs = Vec::new();
    let job_with = |p: &scenario::bench::Placement,
                    variant: TableRow,
                    sdf: SdfKind,
                    solver: SolverKind,
                    s_grad: Option<f64>| Job {
        shape: shape.to_string(),
        placement: *p,
        variant,
        sdf,
        solver,
        s_grad,
    };
    let job =
        |p: &scenario::bench::Placement, variant: TableRow, sdf: SdfKind, s_grad: Option<f64>| {
            job_with(p, variant, sdf, SolverKind::Convex, s_grad)
        };
    for p in placements {
        for &k in kinds {
            if k == SdfKind::Hm {
                let dt = TableRow {
                    method: Method::Dt,
                    swept: false,
                    support: false,
                };
                jobs.push(job(p, dt, k, None));
                continue;
            }
            for v in TABLE_II {
                jobs.push(job(p, v, k, None));
            }
            // The compact-support rows, on single obstacles.
            if support_rows && p.second.is_none() {
                for v in scenario::bench::SUPPORT_ROWS {
                    jobs.push(job(p, v, k, None));
                }
            }
        }
        // The two-circle scene: the Table II rows only.
        if p.second.is_some() {
            continue;
        }
        if !quick && kinds.contains(&SdfKind::Gp) {
            for v in &TABLE_II[..4] {
                let default: f64 = if v.method == Method::Sddc { 0.05 } else { 0.1 };
                for s in [0.05, 0.1, 0.2] {
                    if (s - default).abs() > 1e-12 {
                        jobs.push(job(p, *v, SdfKind::Gp, Some(s)));
                    }
                }
            }
        }
        // Other flow solvers: the six flow rows (SDDC, SDC, DT, each with and without the
        // swept factor) on the exact field.
        for &solver in solvers.iter().filter(|s| **s != SolverKind::Convex) {
            for v in &TABLE_II[..6] {
                jobs.push(job_with(p, *v, SdfKind::Gp, solver, None));
            }
        }
    }
    jobs
}

/// Every placement of one shape: each obstacle's, then the two-circle scenes if asked for.
fn shape_placements(
    shape: &formats::lasa::Shape,
    skill: &scenario::skill::Skill<2>,
    count: usize,
    seed: u64,
    two_circles: bool,
) -> Result<Vec<scenario::bench::Placement>> {
    let mut placements = Vec::new();
    for obstacle in ALL_OBSTACLES {
        placements.extend(scenario::bench::placements(
            shape, skill, obstacle, count, seed,
        )?);
    }
    if two_circles {
        placements.extend(scenario::bench::two_circle_placements(
            shape, skill, count, seed,
        )?);
    }
    Ok(placements)
}

/// Runs the command.
pub fn run(data: &LasaDataset, a: BenchArgs) -> Result<()> {
    let shard = match &a.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::ALL,
    };
    let kinds = a
        .fields
        .iter()
        .map(|f| kind(f))
        .collect::<Result<Vec<_>>>()?;
    if kinds.is_empty() {
        bail!("--fields: at least one field kind");
    }
    let solvers = a
        .solvers
        .iter()
        .map(|s| match s.trim().to_ascii_lowercase().as_str() {
            "convex" => Ok(SolverKind::Convex),
            "euler" => Ok(SolverKind::Euler),
            "rk4" => Ok(SolverKind::Rk4),
            other => bail!("--solvers: unknown solver {other:?} (convex, euler, rk4)"),
        })
        .collect::<Result<Vec<_>>>()?;
    let count = a.placements.unwrap_or(if a.quick {
        4
    } else {
        scenario::bench::PLACEMENTS
    });
    if count == 0 {
        bail!("--placements must be positive");
    }
    let names: Vec<&str> = if a.shapes.len() == 1 && a.shapes[0].eq_ignore_ascii_case("all") {
        formats::lasa::SHAPES.to_vec()
    } else {
        a.shapes
            .iter()
            .map(|s| formats::lasa::resolve_name(s))
            .collect::<Result<_, _>>()?
    };
    if let Some(t) = a.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .context("setting up the thread pool")?;
    }
    if !a.merge {
        let skill_name = a.skill.name();
        let marker = a.out.join("skill.txt");
        match std::fs::read_to_string(&marker) {
            Ok(held) if held.trim() != skill_name => bail!(
                "{} holds runs of the {} skill, not {skill_name}: pass --skill {} to resume them, or another --out",
                a.out.display(),
                held.trim(),
                held.trim()
            ),
            Ok(_) => {}
            Err(_) => crate::write(&marker, &format!("{skill_name}\n"))?,
        }
        println!("skill: {skill_name}");
        let cache = crate::workspace_root().join(&a.cache.dir);
        let fields = fields(&kinds, &cache)?;
        for name in &names {
            let shape = data.load(name)?;
            let (skill, _, _) =
                crate::train_skill::trained_skill(&shape, a.skill, a.epochs, &cache)?;
            let two_circles = a.two_circles || shape.name.starts_with("Multi_Models");
            let placed = shape_placements(&shape, &skill, count, a.seed, two_circles);
            // Over several shapes one whose skill leaves no room for an obstacle (its paths
            // stall next to the starts) is recorded and skipped; alone it is an error.
            let placements = match placed {
                Ok(p) => p,
                Err(e) if names.len() > 1 => {
                    let reason = format!("{e:#}");
                    eprintln!("skipping {}: {reason}", shape.name);
                    crate::write(
                        &a.out.join("skipped").join(format!("{}.txt", shape.name)),
                        &reason,
                    )?;
                    continue;
                }
                Err(e) => return Err(e),
            };
            let jobs = plan(
                shape.name,
                &placements,
                &kinds,
                &solvers,
                a.quick,
                a.support_rows,
            );
            let mine = (0..jobs.len()).filter(|k| shard.owns(*k)).count();
            let b = crate::progress::Progress::new(
                mine as u64,
                format!("{} ({} jobs)", shape.name, jobs.len()),
                "runs",
            );
            bench::run_jobs(&shape, &skill, &fields, &jobs, shard, &a.out, &|| b.inc(1))?;
            b.finish_and_clear();
        }
    }
    let results = bench::collect_results(&a.out)?;
    if results.is_empty() {
        bail!("no results under {}", a.out.join("runs").display());
    }
    crate::write(
        &a.out.join("results.json"),
        &serde_json::to_string_pretty(&results)?,
    )?;
    let set = GroupSet {
        groups: reports::tables::group_results(&results),
        skipped: skipped(&a.out)?,
    };
    crate::write(
        &a.out.join("groups.json"),
        &serde_json::to_string_pretty(&set)?,
    )?;
    let tables = reports::tables::tables_from_groups(&set.groups);
    crate::write(&a.out.join("tables.md"), &tables)?;
    let figure =
        reports::tables::metrics_figure(&results).context("drawing figures/metrics.svg")?;
    crate::write(&a.out.join("figures").join("metrics.svg"), &figure)?;
    println!("{tables}");
    eprintln!(
        "wrote {}/{{results.json, groups.json, tables.md, runs/, logs/, figures/}} ({} results)",
        a.out.display(),
        results.len()
    );
    Ok(())
}

/// The groups of a run and the shapes it skipped (`DIR/groups.json`, and committed for the
/// many-shape run).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GroupSet {
    /// See [`reports::tables::group_results`].
    pub groups: Vec<reports::tables::Group>,
    /// Shapes without placements, with the reason.
    pub skipped: BTreeMap<String, String>,
}

/// The shapes a run skipped (`DIR/skipped/<shape>.txt`), with their reasons.
fn skipped(dir: &std::path::Path) -> Result<BTreeMap<String, String>> {
    let mut out = BTreeMap::new();
    let sub = dir.join("skipped");
    if !sub.is_dir() {
        return Ok(out);
    }
    for entry in std::fs::read_dir(&sub).with_context(|| format!("reading {}", sub.display()))? {
        let path = entry?.path();
        if path.extension().is_some_and(|e| e == "txt")
            && let Some(stem) = path.file_stem().and_then(|s| s.to_str())
        {
            out.insert(stem.to_string(), std::fs::read_to_string(&path)?);
        }
    }
    Ok(out)
}

/// Where one skill's committed LASA study lives: the results of the Sine grid and the groups
/// of the many-shape run (every rollout of 30 shapes would be ≈ 40 MB), and their renderings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Committed {
    /// The skill every method bent.
    pub skill: SkillKind,
    /// The Sine grid's results (`cargo xtask tables --from DIR`).
    pub results: &'static str,
    /// Their rendering.
    pub tables: &'static str,
    /// The many-shape run's groups (`cargo xtask tables --from-all DIR`).
    pub groups: &'static str,
    /// Their rendering.
    pub all_tables: &'static str,
}

/// The committed study of `skill`: the NCDS's under the original names, the flow skill's
/// beside them.
pub fn committed(skill: SkillKind) -> Committed {
    match skill {
        SkillKind::Ncds => Committed {
            skill,
            results: "docs/benchmarks/lasa-results.json",
            tables: "docs/benchmarks/lasa.md",
            groups: "docs/benchmarks/lasa-all-groups.json",
            all_tables: "docs/benchmarks/lasa-all.md",
        },
        SkillKind::Flow => Committed {
            skill,
            results: "docs/benchmarks/lasa-flow-results.json",
            tables: "docs/benchmarks/lasa-flow.md",
            groups: "docs/benchmarks/lasa-flow-all-groups.json",
            all_tables: "docs/benchmarks/lasa-flow-all.md",
        },
    }
}

/// The sentence each rendering opens with: which skill every method bends.
fn skill_sentence(skill: SkillKind) -> &'static str {
    match skill {
        SkillKind::Flow => {
            "The skill every method bends: the flow skill of `crates/skill-flow` \
             (contractive by construction in its own metric, decision 0018; its reproductions: \
             `docs/benchmarks/skill-flow-lasa.md`), `bench-lasa --skill flow`, the default."
        }
        SkillKind::Ncds => {
            "The skill every method bends: the paper's NCDS (`crates/ncds`; its \
             reproductions: `docs/benchmarks/ncds-lasa.md`), `bench-lasa --skill ncds`."
        }
    }
}

/// The skill of a bench-lasa output directory, from its `skill.txt` (directories written
/// before the flow skill existed have none: theirs is the NCDS).
fn skill_of(dir: &std::path::Path) -> Result<SkillKind> {
    let path = dir.join("skill.txt");
    match std::fs::read_to_string(&path) {
        Ok(text) => match text.trim() {
            "flow" => Ok(SkillKind::Flow),
            "ncds" => Ok(SkillKind::Ncds),
            other => bail!("{}: unknown skill {other:?} (flow, ncds)", path.display()),
        },
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(SkillKind::Ncds),
        Err(e) => Err(e).with_context(|| format!("reading {}", path.display())),
    }
}

/// The Sine study's tables as rendered from a set of results.
pub fn render_doc(at: &Committed, results: &[scenario::bench::JobResult]) -> String {
    format!(
        "# Benchmarks: the LASA study ({} skill)\n\n\
         Rendered by `cargo xtask tables` from `{}` (written by `cargo xtask \
         bench-lasa --out DIR` and copied with `cargo xtask tables --from DIR`); do not edit by \
         hand. {} Placements, jobs, the speed limit and the units: \
         `docs/decisions/0012-lasa-benchmark.md`; what agrees with the paper and what does \
         not: `docs/benchmarks/lasa-findings.md`; the paper's Tables III and IV (time per step \
         and per flow solver): `docs/benchmarks/timing.md` (`cargo xtask bench-timing`); the \
         same study over every LASA shape: `{}`.\n\n{}",
        at.skill.name(),
        at.results,
        skill_sentence(at.skill),
        at.all_tables,
        reports::tables::tables_markdown(results)
    )
}

/// The many-shape tables as rendered from the groups of a many-shape run.
pub fn render_all_doc(at: &Committed, set: &GroupSet) -> String {
    let groups = &set.groups;
    let skipped = if set.skipped.is_empty() {
        String::new()
    } else {
        let mut t = String::from("Skipped (no placement possible):");
        for (shape, reason) in &set.skipped {
            t.push_str(&format!(" {shape} ({reason});"));
        }
        t.pop();
        t.push_str(".\n\n");
        t
    };
    let placements = groups
        .iter()
        .filter(|g| {
            g.variant == scenario::bench::TABLE_II[0] && g.sdf == SdfKind::Gp && g.s_grad.is_none()
        })
        .map(|g| g.sums.count)
        .max()
        .unwrap_or(0);
    format!(
        "# Benchmarks: the LASA study over every shape ({} skill)\n\n\
         Rendered by `cargo xtask tables` from `{}` (the sums of each group of \
         rollouts: shape × obstacle × method × field × solver × gain, written by `cargo xtask \
         bench-lasa --shapes all --out DIR` as `DIR/groups.json` and copied with `cargo xtask \
         tables --from-all DIR`); do not edit by hand. {} Up to {placements} placements per \
         obstacle and shape; the choices are those of the Sine study \
         (`{}`, `docs/decisions/0012-lasa-benchmark.md`); the reading: \
         `docs/benchmarks/lasa-findings.md`. The paper's values (in parentheses) are its Sine \
         figures, for scale only.\n\n{skipped}{}",
        at.skill.name(),
        at.groups,
        skill_sentence(at.skill),
        at.tables,
        reports::tables::tables_from_groups(groups)
    )
}

/// Reads a committed JSON file.
fn read_json<T: serde::de::DeserializeOwned>(path: &std::path::Path) -> Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// Writes `doc` to `path`, or with `check` fails if the file there differs.
fn write_or_check(path: &std::path::Path, doc: &str, check: bool, what: usize) -> Result<()> {
    if check {
        let committed =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        if committed != doc {
            bail!(
                "{} is stale: run `cargo xtask tables` and commit it",
                path.display()
            );
        }
        eprintln!("{} is up to date ({what} results)", path.display());
    } else {
        crate::write(path, doc)?;
        eprintln!("wrote {} ({what} results)", path.display());
    }
    Ok(())
}

/// `cargo xtask tables [--from DIR] [--from-all DIR] [--check]`: `--from` and `--from-all`
/// replace the committed results of the skill the directory's runs bent (its `skill.txt`);
/// then every skill's committed study that exists is rendered (or checked).
pub fn tables(
    root: &std::path::Path,
    from: Option<PathBuf>,
    from_all: Option<PathBuf>,
    check: bool,
) -> Result<()> {
    let collect = |dir: &std::path::Path| -> Result<(Committed, Vec<scenario::bench::JobResult>)> {
        let results = bench::collect_results(dir)?;
        if results.is_empty() {
            bail!("no results under {}", dir.join("runs").display());
        }
        Ok((committed(skill_of(dir)?), results))
    };
    if let Some(dir) = from {
        let (at, results) = collect(&dir)?;
        crate::write(&root.join(at.results), &serde_json::to_string(&results)?)?;
    }
    if let Some(dir) = from_all {
        let (at, results) = collect(&dir)?;
        let set = GroupSet {
            groups: reports::tables::group_results(&results),
            skipped: skipped(&dir)?,
        };
        crate::write(&root.join(at.groups), &serde_json::to_string_pretty(&set)?)?;
    }
    let mut rendered = 0;
    for at in [SkillKind::Flow, SkillKind::Ncds].map(committed) {
        let results_path = root.join(at.results);
        if results_path.exists() {
            let results: Vec<scenario::bench::JobResult> = read_json(&results_path)?;
            let doc = render_doc(&at, &results);
            write_or_check(&root.join(at.tables), &doc, check, results.len())?;
            rendered += 1;
        }
        let groups_path = root.join(at.groups);
        if groups_path.exists() {
            let set: GroupSet = read_json(&groups_path)?;
            let count = set.groups.iter().map(|g| g.sums.count).sum();
            write_or_check(
                &root.join(at.all_tables),
                &render_all_doc(&at, &set),
                check,
                count,
            )?;
            rendered += 1;
        }
    }
    if rendered == 0 {
        bail!(
            "no committed results under {}: run `cargo xtask bench-lasa` and `cargo xtask tables --from results/bench-lasa`",
            root.join("docs/benchmarks").display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A results directory names its skill in skill.txt; none means the NCDS (directories
    /// from before the flow skill); anything else is an error naming the file. The two
    /// skills' committed studies never share a file.
    #[test]
    fn a_results_directory_names_its_skill_and_each_skill_has_its_own_files() {
        let dir = std::env::temp_dir().join(format!("sdt-skill-of-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert_eq!(skill_of(&dir).unwrap(), SkillKind::Ncds);
        std::fs::write(dir.join("skill.txt"), "flow\n").unwrap();
        assert_eq!(skill_of(&dir).unwrap(), SkillKind::Flow);
        std::fs::write(dir.join("skill.txt"), "ncds").unwrap();
        assert_eq!(skill_of(&dir).unwrap(), SkillKind::Ncds);
        std::fs::write(dir.join("skill.txt"), "gmm\n").unwrap();
        let e = skill_of(&dir).unwrap_err().to_string();
        assert!(e.contains("skill.txt") && e.contains("gmm"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
        let (f, n) = (committed(SkillKind::Flow), committed(SkillKind::Ncds));
        let files = |c: Committed| [c.results, c.tables, c.groups, c.all_tables];
        for a in files(f) {
            assert!(!files(n).contains(&a), "{a} is shared");
        }
    }

    /// With another solver than Convex, the six flow rows (each with and without the swept
    /// factor) run on the exact field with it, and nothing else does.
    #[test]
    fn other_solvers_run_the_six_flow_rows_on_the_exact_field() {
        let p = scenario::bench::Placement {
            obstacle: ObstacleKind::Circle,
            index: 0,
            demo: 1,
            fraction: 0.5,
            center: [0.0, 0.0],
            size: 1.0,
            second: None,
        };
        let kinds = [SdfKind::Gp, SdfKind::Bp];
        let convex = plan("Sine", &[p], &kinds, &[SolverKind::Convex], true, false);
        let all = plan(
            "Sine",
            &[p],
            &kinds,
            &[SolverKind::Convex, SolverKind::Euler, SolverKind::Rk4],
            true,
            false,
        );
        assert_eq!(convex.len(), 16);
        assert_eq!(all.len(), 16 + 2 * 6);
        for solver in [SolverKind::Euler, SolverKind::Rk4] {
            let rows: Vec<TableRow> = all
                .iter()
                .filter(|j| j.solver == solver)
                .inspect(|j| assert_eq!(j.sdf, SdfKind::Gp))
                .map(|j| j.variant)
                .collect();
            assert_eq!(rows, TABLE_II[..6].to_vec());
            assert_eq!(rows.iter().filter(|v| v.swept).count(), 3);
        }
    }
}
