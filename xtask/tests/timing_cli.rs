//! `cargo xtask bench-timing --quick` end to end on Sine with a barely trained skill: the JSON
//! has the keys and every Table III/IV cell of the requested fields, the Markdown shows
//! them, no docs page is written, and bad options are named.

mod common;

use std::path::Path;
use std::process::Output;

/// `bench-timing --quick` with a fresh cache and output under `tmp` and `extra` options; the
/// run must succeed. Returns the output, the cells of timing.json and timing.md.
fn quick_run(tmp: &Path, extra: &[&str]) -> (Output, Vec<serde_json::Value>, String) {
    let (cache, out) = (tmp.join("cache"), tmp.join("out"));
    let mut args = vec![
        "bench-timing",
        "--quick",
        "--cache",
        cache.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    let o = common::xtask_command().args(&args).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cells =
        serde_json::from_str(&std::fs::read_to_string(out.join("timing.json")).unwrap()).unwrap();
    let md = std::fs::read_to_string(out.join("timing.md")).unwrap();
    (o, cells, md)
}

#[test]
fn a_quick_run_writes_every_cell_as_json_and_markdown() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, cells, md) = quick_run(
        tmp.path(),
        &[
            "--fields", "gp", "--tables", "III,IV", "--passes", "1", "--epochs", "2",
        ],
    );
    // Table III: 6 method rows on GP + NCDS alone; Table IV: 3 solvers × (flow, step).
    let count = |t: &str| cells.iter().filter(|c| c["table"] == t).count();
    assert_eq!((count("III"), count("IV")), (7, 6));
    for c in &cells {
        let ours = c["ours_us"].as_f64().unwrap();
        assert!(ours.is_finite() && ours > 0.0, "{c}");
        if let Some(p) = c["paper_ms"].as_f64() {
            let r = c["ratio"].as_f64().unwrap();
            assert!((r - p * 1e3 / ours).abs() < 1e-9 * r, "{c}");
        } else {
            assert!(c["ratio"].is_null(), "{c}");
        }
    }
    let sdc = cells
        .iter()
        .find(|c| c["table"] == "III" && c["row"] == "SDC")
        .unwrap();
    assert_eq!(
        (sdc["column"].as_str(), sdc["paper_ms"].as_f64()),
        (Some("GP"), Some(2.2))
    );
    assert!(
        md.contains("### Table III") && md.contains("### Table IV"),
        "{md}"
    );
    assert!(
        md.contains("| SDC, lean |") && md.contains("| flow, RK4-10 |"),
        "{md}"
    );
    assert!(!md.contains("| SDC | |"), "an empty SDC cell: {md}");
}

#[test]
fn bad_options_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    for (bad, needle) in [
        (vec!["--fields", "voxels"], "--fields"),
        (vec!["--passes", "0"], "--passes"),
        (vec!["--tables", "V"], "--tables"),
        (vec!["--rounds", "0"], "--rounds"),
        (vec!["--shape", "Hexagon"], "Hexagon"),
    ] {
        let mut args = vec![
            "bench-timing",
            "--quick",
            "--cache",
            tmp.path().to_str().unwrap(),
            "--out",
            tmp.path().to_str().unwrap(),
        ];
        args.extend(bad);
        let o = common::xtask_command().args(&args).output().unwrap();
        assert!(!o.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn the_robot_figure_times_both_searches_at_every_cloud_size() {
    let tmp = tempfile::tempdir().unwrap();
    let (o, cells, md) = quick_run(tmp.path(), &["--tables", "13"]);
    // Both searches at every size, the all-cores exact search where a cloud fills a block,
    // and the exact search at 1000 points alone for the cost model.
    assert_eq!(cells.len(), 8);
    let cost = cells
        .iter()
        .find(|c| c["table"] == "cost")
        .expect("the cost model's cell");
    assert_eq!(cost["row"], "Panda exact cloud search, 1000 points");
    assert!(cost["ours_us"].as_f64().unwrap() > 0.0);
    let parallel = cells
        .iter()
        .find(|c| c["row"].as_str().unwrap().contains("`cloud_query_par`"))
        .expect("the all-cores row");
    assert_eq!(parallel["column"], "1000 points");
    for n in [10, 100, 1000] {
        for row in ["every point (exact search)", "nearest point first"] {
            let c = cells
                .iter()
                .find(|c| c["column"] == format!("{n} points").as_str() && c["row"] == row)
                .unwrap_or_else(|| panic!("{n} {row}"));
            assert!(c["ours_us"].as_f64().unwrap() > 0.0 && c["paper_ms"].is_null());
        }
    }
    assert!(
        md.contains("### Fig. 13")
            && md.contains("- 100 points: nearest point first chose another point than"),
        "{md}"
    );
    // The counted search: its row in the cost table, with a count of at least every run of
    // 16 points' ball (16 FLOP) and the 11 links' bounds over it (17 FLOP each), and the
    // evaluations per point.
    let row = md
        .lines()
        .find(|l| l.starts_with("| Panda exact cloud search, 1000 points"))
        .unwrap_or_else(|| panic!("{md}"));
    let flops: u64 = row
        .split('|')
        .nth(2)
        .unwrap()
        .trim()
        .trim_start_matches("≥ ")
        .parse()
        .unwrap();
    assert!(flops > 1000_u64.div_ceil(16) * (16 + 11 * 17), "{row}");
    assert!(md.contains("1000 points, exact search: "), "{md}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("1000 points: nearest point first chose another point than the exact"),
        "{stdout}"
    );
}
