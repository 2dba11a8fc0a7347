//! The committed results of the study, the page `cargo xtask tables` renders from them, and
//! the results as the report's rows.

use std::path::Path;

use anyhow::{Context, Result};
use experiments::robot_study::{RolloutResult, TrackerKind};

/// The committed results of the study (from `tables --from-dishwasher`).
pub const COMMITTED_RESULTS: &str = "docs/benchmarks/dishwasher-results.json";
/// The committed loop timing.
pub const COMMITTED_LOOP: &str = "docs/benchmarks/dishwasher-loop.json";
/// The committed perturbations.
pub const COMMITTED_PERTURBATIONS: &str = "docs/benchmarks/dishwasher-perturbations.json";
/// The page rendered from them.
pub const COMMITTED_TABLES: &str = "docs/benchmarks/dishwasher-tables.md";

/// The page of the committed results (and loop timing, if committed), or `None` without
/// committed results.
pub fn committed_page(root: &Path) -> Result<Option<(String, usize)>> {
    let path = root.join(COMMITTED_RESULTS);
    if !path.exists() {
        return Ok(None);
    }
    let read =
        |p: &Path| std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()));
    let results: Vec<RolloutResult> = serde_json::from_str(&read(&path)?)
        .with_context(|| format!("parsing {}", path.display()))?;
    let loop_path = root.join(COMMITTED_LOOP);
    let timing: Option<reports::robot_study::LoopReport> = if loop_path.exists() {
        Some(
            serde_json::from_str(&read(&loop_path)?)
                .with_context(|| format!("parsing {}", loop_path.display()))?,
        )
    } else {
        None
    };
    let perturb_path = root.join(COMMITTED_PERTURBATIONS);
    let perturbed: Vec<reports::robot_study::PerturbationReport> = if perturb_path.exists() {
        serde_json::from_str(&read(&perturb_path)?)
            .with_context(|| format!("parsing {}", perturb_path.display()))?
    } else {
        Vec::new()
    };
    let page = reports::robot_page::page(
        "The dishwasher study: tables (`cargo xtask bench-dishwasher`)",
        &results_rows(&results),
        &perturbed,
        timing.as_ref(),
    );
    Ok(Some((page, results.len())))
}

/// Copies a `bench-dishwasher` output directory's results and loop timing into the committed
/// files.
pub fn commit_results(root: &Path, dir: &Path) -> Result<()> {
    for (from, to) in [
        ("results.json", COMMITTED_RESULTS),
        ("loop-timing.json", COMMITTED_LOOP),
        ("perturbations.json", COMMITTED_PERTURBATIONS),
    ] {
        let text = std::fs::read_to_string(dir.join(from))
            .with_context(|| format!("reading {}", dir.join(from).display()))?;
        experiments::files::write_atomic(&root.join(to), text.as_bytes())?;
    }
    Ok(())
}

/// The results as the report's rows.
pub(super) fn results_rows(results: &[RolloutResult]) -> Vec<reports::robot_study::Row> {
    results
        .iter()
        .map(|r| reports::robot_study::Row {
            task: r.task.clone(),
            method: r.method.name().to_string(),
            field: r.field.clone(),
            attached: r.job.spec.attached,
            solver: r.solver.name().to_string(),
            nearest_first: r.job.spec.nearest_first,
            ideal_tracker: r.job.spec.tracker == TrackerKind::Ideal,
            exact_cloud: r.job.spec.exact_cloud,
            support: r.job.spec.support,
            tapered_fallback: r.job.spec.tapered_fallback,
            fresh_map: r.fresh_map,
            placement: r.placement.as_ref().map(|p| p.index),
            success: r.success,
            collision_free: r.collision_free,
            reached: r.reached,
            d_min_true: r.d_min_true,
            goal_error_m: r.goal_error_m,
            dtwd_demo_m: r.dtwd_demo_m,
            rfc: r.rfc,
            mj: r.mj,
            vm: r.vm,
            duration_s: r.duration_s,
            fallback_share: r.fallback_cycles as f64
                / (r.duration_s / experiments::robot_study::PERIOD)
                    .round()
                    .max(1.0),
            followed: r
                .followed
                .as_ref()
                .map(|f| reports::robot_study::FollowedEnd {
                    released: f.released,
                    slipped: f.slipped,
                }),
        })
        .collect()
}
