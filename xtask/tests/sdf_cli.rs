//! `cargo xtask fit-sdf` and `sdf-query` end to end: a fitted circle has a small near-surface
//! error and the right sign, the query answers what the model file says, and a second run comes
//! from the cache.

use std::process::Command;

use fields::{Circle, DistanceField};
use nalgebra::Vector2;

fn run(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn fit_query_and_cache() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let cache = tmp.path().join("cache");
    let args = [
        "fit-sdf",
        "--shape",
        "circle",
        "--kind",
        "bp",
        "--out",
        out.to_str().unwrap(),
        "--cache",
        cache.to_str().unwrap(),
    ];
    run(&args);
    let dir = out.join("circle-bp");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["obstacle"]["kind"], "circle");
    assert_eq!(report["obstacle"]["parameters"]["radius"], 0.5);
    assert_eq!(report["cached"], false);
    let band_mae = report["validation"]["band_mae"].as_f64().unwrap();
    assert!(band_mae > 0.0 && band_mae < 0.01, "{band_mae}");
    assert!(
        std::fs::read_to_string(dir.join("contours.svg"))
            .unwrap()
            .contains("<svg")
    );

    // Query at known points: centre (inside), surface, far outside.
    let points = tmp.path().join("p.csv");
    std::fs::write(&points, "x0,x1\n0,0\n0.5,0\n0,-0.5\n0.9,0.9\n3,0\n").unwrap();
    let values = tmp.path().join("v.csv");
    run(&[
        "sdf-query",
        "--model",
        dir.join("model.json").to_str().unwrap(),
        "--points",
        points.to_str().unwrap(),
        "--out",
        values.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&values).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("x0,x1,value,g0,g1"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 5);
    let (field, _) = experiments::sdf_file::load(&dir).unwrap();
    let experiments::sdf_file::LoadedSdf::Bernstein2(field) = field else {
        panic!("expected a 2-D Bernstein field");
    };
    let circle = Circle::new(Vector2::zeros(), 0.5).unwrap();
    for (i, r) in rows.iter().enumerate() {
        let p = Vector2::new(r[0], r[1]);
        let (v, g) = field.distance_and_gradient(&p);
        assert_eq!(
            (r[2], r[3], r[4]),
            (v, g[0], g[1]),
            "query differs from the file at {p:?}"
        );
        // Surface points and the far point are accurate; the centre (a cone tip) is only signed.
        if i != 0 {
            assert!((v - circle.distance(&p)).abs() < 0.02, "at {p:?}: {v}");
        }
    }
    assert!(rows[0][2] < 0.0 && rows[3][2] > 0.0 && rows[4][2] > 2.0);

    // The second run is served from the cache.
    run(&args);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["cached"], true);

    // Mismatched dimension and a missing model are clear errors.
    std::fs::write(&points, "x0,x1,x2\n0,0,0\n").unwrap();
    let bad = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["sdf-query", "--model", dir.to_str().unwrap(), "--points"])
        .arg(&points)
        .args(["--out", values.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("3-D points but the model is 2-D"));

    // A point far outside the model's domain gets no answer (it used to get `inf` with a
    // zero gradient); the box is [-0.7, 0.7]², so the domain reaches 7 from the centre.
    std::fs::write(&points, "x0,x1\n0,0\n1e300,0\n").unwrap();
    let far = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["sdf-query", "--model", dir.to_str().unwrap(), "--points"])
        .arg(&points)
        .args(["--out", values.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!far.status.success());
    let err = String::from_utf8_lossy(&far.stderr);
    assert!(
        err.contains(
            "line 3: point (1.000e300, 0) is outside the model's query domain, 7.000 of [0.0, 0.0]"
        ),
        "{err}"
    );
    // A --model that names another file in the directory, or nothing at all, is refused (it
    // used to load the directory's model.json and answer).
    std::fs::write(&points, "x0,x1\n0,0\n").unwrap();
    std::fs::write(dir.join("mlp.json"), "{}").unwrap();
    for (model, needle) in [
        (
            dir.join("mlp.json"),
            "not a model directory or its model.json",
        ),
        (dir.join("absent.json"), "no such file or directory"),
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
            .args(["sdf-query", "--model", model.to_str().unwrap(), "--points"])
            .arg(&points)
            .args(["--out", values.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(!o.status.success(), "{}", model.display());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{}: {err}", model.display());
    }
}
