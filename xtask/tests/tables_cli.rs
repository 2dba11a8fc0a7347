//! The committed LASA tables of both skills (`docs/benchmarks/lasa.md`, `lasa-all.md`,
//! `lasa-flow.md`, `lasa-flow-all.md`) are a fresh rendering of the committed results:
//! `cargo xtask tables --check` passes, and the numbers in the file are the means of the
//! committed results recomputed here from the JSON alone.

use std::path::Path;
use std::process::Command;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

#[test]
fn the_committed_tables_are_up_to_date() {
    let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["tables", "--check"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_table_cell_is_the_mean_of_the_committed_results() {
    // Both skills' committed Sine studies (the flow skill's and the NCDS's).
    for (results, doc) in [
        (
            "docs/benchmarks/lasa-flow-results.json",
            "docs/benchmarks/lasa-flow.md",
        ),
        (
            "docs/benchmarks/lasa-results.json",
            "docs/benchmarks/lasa.md",
        ),
    ] {
        sine_cell_is_the_mean_of_its_results(results, doc);
    }
}

fn sine_cell_is_the_mean_of_its_results(results: &str, doc: &str) {
    let text = std::fs::read_to_string(root().join(results)).unwrap();
    let results: serde_json::Value = serde_json::from_str(&text).unwrap();
    // SDDC_inv on GP with the default gain: mean VM and the success rate, by hand.
    let (mut n, mut vm, mut ok) = (0usize, 0.0, 0usize);
    for r in results.as_array().unwrap() {
        let job = &r["job"];
        if job["variant"]["method"] == "sddc"
            && job["variant"]["swept"] == false
            // The compact-support row is another row (the field is absent without it).
            && job["variant"].get("support").is_none_or(|s| s == false)
            && job["sdf"] == "gp"
            && job["solver"] == "convex"
            && job["s_grad"].is_null()
        {
            n += 1;
            let m = &r["metrics"];
            vm += m["vm"].as_f64().unwrap();
            ok += usize::from(
                m["collision_free"].as_bool().unwrap() && m["reached_goal"].as_bool().unwrap(),
            );
        }
    }
    assert!(n > 0);
    let doc = std::fs::read_to_string(root().join(doc)).unwrap();
    let row = doc
        .lines()
        .find(|l| l.starts_with("| SDDC_inv | gp |"))
        .unwrap();
    assert!(
        row.starts_with(&format!("| SDDC_inv | gp | {n} |")),
        "{row}"
    );
    assert!(
        row.contains(&format!("{:.2} (0.57)", vm / n as f64)),
        "{row}"
    );
    assert!(
        row.contains(&format!("{:.1} %", 100.0 * ok as f64 / n as f64)),
        "{row}"
    );
}

#[test]
fn a_cell_of_the_many_shape_tables_is_the_mean_of_the_committed_groups() {
    // Both skills' committed many-shape studies (the flow skill's and the NCDS's).
    for (groups, doc) in [
        (
            "docs/benchmarks/lasa-flow-all-groups.json",
            "docs/benchmarks/lasa-flow-all.md",
        ),
        (
            "docs/benchmarks/lasa-all-groups.json",
            "docs/benchmarks/lasa-all.md",
        ),
    ] {
        many_shape_cell_is_the_mean_of_its_groups(groups, doc);
    }
}

fn many_shape_cell_is_the_mean_of_its_groups(groups: &str, doc: &str) {
    let text = std::fs::read_to_string(root().join(groups)).unwrap();
    let set: serde_json::Value = serde_json::from_str(&text).unwrap();
    // MM on GP, single obstacles: rollouts, mean VM and the collision-free share, by hand.
    let (mut n, mut errors, mut vm, mut free) = (0u64, 0u64, 0.0, 0u64);
    for g in set["groups"].as_array().unwrap() {
        if g["variant"]["method"] == "mm"
            && g["sdf"] == "gp"
            && g["solver"] == "convex"
            && g["s_grad"].is_null()
            && g.get("obstacles").is_none()
        {
            let s = &g["sums"];
            n += s["count"].as_u64().unwrap();
            errors += s["errors"].as_u64().unwrap();
            vm += s["vm"].as_f64().unwrap();
            free += s["collision_free"].as_u64().unwrap();
        }
    }
    assert!(n > 0, "{groups}");
    let doc = std::fs::read_to_string(root().join(doc)).unwrap();
    let row = doc.lines().find(|l| l.starts_with("| MM | gp |")).unwrap();
    assert!(row.starts_with(&format!("| MM | gp | {n} |")), "{row}");
    assert!(
        row.contains(&format!("{:.2} (0.45)", vm / (n - errors) as f64)),
        "{row}"
    );
    assert!(
        row.contains(&format!("{:.1} %", 100.0 * free as f64 / n as f64)),
        "{row}"
    );
}
