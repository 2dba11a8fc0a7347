//! `cargo xtask fit-panda` (and later `panda-query`): the Panda's robot distance field.

use std::path::Path;

use crate::progress::Progress;
use anyhow::{Context, Result};
use kinematics_panda::{Panda, RdfConfig, RobotMeshes};

/// Fits (or loads) the RDF with `config`, writes `out/{report.json, contours.svg, model/}` and
/// prints the per-link table.
pub fn fit_panda(config: &RdfConfig, cache: &Path, out: &Path) -> Result<()> {
    let panda = Panda::new();
    let meshes = RobotMeshes::new(&panda).context("loading the vendored collision meshes")?;
    let bar = Progress::new(meshes.links().len() as u64, "fitting links", "links");
    let (rdf, report) =
        experiments::panda::fit_or_load(&panda, &meshes, config, cache, |done, _| {
            bar.set_position(done as u64)
        })?;
    bar.finish_and_clear();
    crate::write(
        &out.join("report.json"),
        &serde_json::to_string_pretty(&report)?,
    )?;
    experiments::panda::save(&out.join("model"), &panda, &rdf, &report.cache_key)?;
    experiments::panda::contours_svg(
        &out.join("contours.svg"),
        &panda,
        &meshes,
        &rdf,
        &experiments::panda::ready(),
    )?;
    println!(
        "RDF n = {} ({}): whole robot near the surface (|d| < 3 cm) MAE {:.2} mm, RMSE {:.2} mm, max {:.1} mm over {} points; far MAE {:.2} mm",
        report.n,
        if report.cached { "cached" } else { "fitted" },
        1e3 * report.robot_near.mae,
        1e3 * report.robot_near.rmse,
        1e3 * report.robot_near.max,
        report.robot_near.count,
        1e3 * report.robot_far.mae,
    );
    println!("| link | samples | fit [s] | near MAE [mm] | near max [mm] | far MAE [mm] |");
    println!("|---|---|---|---|---|---|");
    for l in &report.links {
        println!(
            "| {} | {} | {:.1} | {:.2} | {:.1} | {:.2} |",
            l.link,
            l.samples,
            l.fit_seconds,
            1e3 * l.near.mae,
            1e3 * l.near.max,
            1e3 * l.far.mae
        );
    }
    eprintln!(
        "wrote {}/{{report.json, contours.svg, model/}}",
        out.display()
    );
    Ok(())
}

/// Answers `input` (configurations and points) with the RDF of `config` (fitted once, cached).
pub fn panda_query(config: &RdfConfig, cache: &Path, input: &Path, output: &Path) -> Result<()> {
    let (panda, query, meshes) = read_query(input)?;
    // The first query fits the field (minutes): say so while it runs.
    let bar = Progress::new(
        meshes.links().len() as u64,
        "robot field (cached after the first fit)",
        "links",
    );
    let (rdf, report) =
        experiments::panda::fit_or_load(&panda, &meshes, config, cache, |done, _| {
            bar.set_position(done as u64)
        })?;
    bar.finish_and_clear();
    if !report.cached {
        eprintln!("fitted the RDF (n = {}) into the cache", report.n);
    }
    let answer = experiments::panda::answer_query(&panda, &meshes, &rdf, &query);
    crate::write(output, &serde_json::to_string_pretty(&answer)?)?;
    eprintln!(
        "wrote {} ({} configurations × {} points)",
        output.display(),
        query.configs.len(),
        query.points.len()
    );
    Ok(())
}

/// The robot, the query in `input` (checked against its limits) and its meshes: what every
/// `panda-query` field starts from.
pub(crate) fn read_query(
    input: &Path,
) -> Result<(Panda, experiments::panda::QueryInput, RobotMeshes)> {
    let panda = Panda::new();
    let text =
        std::fs::read_to_string(input).with_context(|| format!("reading {}", input.display()))?;
    let query = experiments::panda::parse_query(&panda, &text)
        .with_context(|| format!("in {}", input.display()))?;
    let meshes = RobotMeshes::new(&panda).context("loading the vendored collision meshes")?;
    Ok((panda, query, meshes))
}
