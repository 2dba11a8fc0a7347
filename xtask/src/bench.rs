//! `cargo xtask bench-lasa`: the paper's LASA study (docs/method.md §6) over every method and field.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use experiments::bench::{self, Shard};
use experiments::lasa::LasaDataset;
use reports::lasa_doc::{Committed, GroupSet, committed, render_all_doc, render_doc};
use scenario::avoid::{CanonicalSdf, SdfKind, SolverKind};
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
            let placed =
                scenario::bench::shape_placements(&shape, &skill, count, a.seed, two_circles);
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
            let jobs = scenario::bench::plan(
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
    from_dishwasher: Option<PathBuf>,
    check: bool,
) -> Result<()> {
    if let Some(dir) = from_dishwasher {
        crate::bench_dishwasher::commit_results(root, &dir)?;
    }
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
    if let Some((page, count)) = crate::bench_dishwasher::committed_page(root)? {
        write_or_check(
            &root.join(crate::bench_dishwasher::COMMITTED_TABLES),
            &page,
            check,
            count,
        )?;
        rendered += 1;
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
    /// from before the flow skill); anything else is an error naming the file.
    #[test]
    fn a_results_directory_names_its_skill() {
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
    }
}
