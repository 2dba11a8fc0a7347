//! `cargo xtask metrics` on its fixtures (see fixtures/make_fixtures.py), every value checked
//! against an independent computation: closed forms for the parabolas' curvature and
//! acceleration, a top-down memoised DTW, brute-force DTWD, angles by atan2.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// Rows of a fixture, as numbers (the header is skipped).
fn rows(name: &str) -> Vec<Vec<f64>> {
    std::fs::read_to_string(fixture(name))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .output()
        .unwrap()
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// DTW by the recursive definition, memoised.
fn dtw_recursive(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    fn go(
        i: usize,
        j: usize,
        a: &[Vec<f64>],
        b: &[Vec<f64>],
        memo: &mut HashMap<(usize, usize), f64>,
    ) -> f64 {
        if let Some(&v) = memo.get(&(i, j)) {
            return v;
        }
        let c = dist(&a[i], &b[j]);
        let v = match (i, j) {
            (0, 0) => c,
            (0, _) => c + go(0, j - 1, a, b, memo),
            (_, 0) => c + go(i - 1, 0, a, b, memo),
            _ => {
                c + go(i - 1, j, a, b, memo)
                    .min(go(i, j - 1, a, b, memo))
                    .min(go(i - 1, j - 1, a, b, memo))
            }
        };
        memo.insert((i, j), v);
        v
    }
    let mut memo = HashMap::new();
    // Fill in order so the recursion depth stays small.
    for i in 0..a.len() {
        for j in 0..b.len() {
            go(i, j, a, b, &mut memo);
        }
    }
    go(a.len() - 1, b.len() - 1, a, b, &mut memo)
}

#[test]
fn metrics_of_the_fixtures_match_independent_computations() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("report.json");
    let base = fixture("base.csv");
    let modulated = fixture("modulated.csv");
    let o = run(&[
        "metrics",
        "--base",
        base.to_str().unwrap(),
        "--modulated",
        modulated.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("| DTWD (58) |"), "{stdout}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let get = |k: &str| {
        r[k].as_f64()
            .unwrap_or_else(|| panic!("{k} missing in {r}"))
    };

    let b: Vec<Vec<f64>> = rows("base.csv").iter().map(|r| vec![r[1], r[2]]).collect();
    let m_rows = rows("modulated.csv");
    let m: Vec<Vec<f64>> = m_rows.iter().map(|r| vec![r[1], r[2]]).collect();

    // Parabolas y = c t²: curvature peaks at 2c, acceleration is 2c everywhere; the stencils are
    // exact for quadratics, so only rounding separates the closed forms from the report.
    assert!((get("max_curvature_base") - 1.0).abs() < 1e-9);
    assert!((get("max_curvature_modulated") - 2.0).abs() < 1e-9);
    assert!((get("rfc") - 1.0).abs() < 1e-9);
    assert!((get("mj") - 1.0).abs() < 1e-9);

    let nearest = |p: &Vec<f64>, set: &[Vec<f64>]| {
        set.iter().map(|q| dist(p, q)).fold(f64::INFINITY, f64::min)
    };
    let dtwd: f64 = b.iter().map(|p| nearest(p, &m)).sum::<f64>()
        + m.iter().map(|p| nearest(p, &b)).sum::<f64>();
    assert!((get("dtwd") - dtwd).abs() < 1e-9 * dtwd);
    let dtw = dtw_recursive(&b, &m);
    assert!((get("dtw") - dtw).abs() < 1e-9 * dtw);

    // VM: the angle from fc to fm by atan2, averaged over the rows where both are non-zero.
    let angles: Vec<f64> = m_rows
        .iter()
        .filter(|r| r[3] != 0.0 || r[4] != 0.0)
        .map(|r| (r[6].atan2(r[5]) - r[4].atan2(r[3])).abs())
        .collect();
    assert_eq!(angles.len(), m_rows.len() - 1);
    let vm = angles.iter().sum::<f64>() / angles.len() as f64;
    assert!((get("vm") - vm).abs() < 1e-12);
    // ... which is the mean of the generator's 0.2 + 0.1 sin(3t).
    let generated: f64 = m_rows[..m_rows.len() - 1]
        .iter()
        .map(|r| 0.2 + 0.1 * (3.0 * r[0]).sin())
        .sum::<f64>()
        / (m_rows.len() - 1) as f64;
    assert!((vm - generated).abs() < 1e-12);

    let dmin = m_rows.iter().map(|r| r[7]).fold(f64::INFINITY, f64::min);
    assert_eq!(get("dmin"), dmin);
    // The closest approach of y = t² − 0.2 to the circle is √0.35 − 0.3 at t² = 0.1.
    assert!((dmin - (0.35f64.sqrt() - 0.3)).abs() < 2e-3);

    let len = |p: &[Vec<f64>]| p.windows(2).map(|w| dist(&w[0], &w[1])).sum::<f64>();
    assert!((get("path_length") - len(&m)).abs() < 1e-12);
    assert!((get("path_length_base") - len(&b)).abs() < 1e-12);
    assert_eq!(r["samples_base"], 201);
    assert_eq!(r["samples_modulated"], 151);
}

#[test]
fn missing_columns_give_null_and_bad_files_name_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.json");
    let base = fixture("base.csv");
    let o = run(&[
        "metrics",
        "--base",
        base.to_str().unwrap(),
        "--modulated",
        base.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert!(r["vm"].is_null() && r["dmin"].is_null());
    assert_eq!(r["dtwd"], 0.0);
    assert_eq!(r["rfc"], 0.0);

    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "t,x0,x1\n0,1,2\n1,2,oops\n").unwrap();
    let o = run(&[
        "metrics",
        "--base",
        base.to_str().unwrap(),
        "--modulated",
        bad.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("line 3") && err.contains("`x1`") && err.contains("bad.csv"),
        "{err}"
    );

    let three_d = dir.path().join("3d.csv");
    std::fs::write(&three_d, "t,x0,x1,x2\n0,0,0,0\n1,1,1,1\n2,2,2,3\n").unwrap();
    let o = run(&[
        "metrics",
        "--base",
        base.to_str().unwrap(),
        "--modulated",
        three_d.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("dimension mismatch"));
}
