//! `cargo xtask train-skill` end to end with barely trained flow skills: the outputs exist in
//! the documented form, the audit finds the model's own metric contracting at the claimed rate
//! everywhere (by construction, whatever the weights), the second run reuses the cached model,
//! LASA-4D runs in four dimensions, and bad requests fail with a message naming them.

mod common;

fn xtask(args: &[&str]) -> std::process::Output {
    common::xtask_command().args(args).output().unwrap()
}

/// `train-skill --model MODEL --shape SHAPE` fails, and its error says `needle`.
fn refused(shape: &str, model: &str, cache: &std::path::Path, out: &std::path::Path, needle: &str) {
    let o = xtask(&[
        "train-skill",
        "--model",
        model,
        "--shape",
        shape,
        "--cache",
        cache.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success(), "{shape} {model}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(needle), "{shape} {model}: {err}");
}

const TINY: [&str; 8] = [
    "--steps",
    "20",
    "--layers",
    "2",
    "--hidden",
    "8",
    "--samples-per-demo",
    "30",
];

#[test]
fn a_tiny_flow_skill_is_trained_scored_audited_and_cached() {
    let tmp = tempfile::tempdir().unwrap();
    let (cache, out) = (tmp.path().join("cache"), tmp.path().join("out"));
    let mut args = vec![
        "train-skill",
        "--shape",
        "sine",
        "--cache",
        cache.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(TINY);
    let first = xtask(&args);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    assert!(String::from_utf8_lossy(&first.stdout).contains("trained"));
    let dir = out.join("Sine");
    for f in [
        "model.json",
        "model.safetensors",
        "report.json",
        "reproductions.csv",
        "field.svg",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["model"], "flow");
    assert_eq!(report["audit"]["metric"], "J_phi^T J_phi");
    assert_eq!(report["audit"]["grid_fraction_violating"], 0.0);
    assert!(report["audit"]["grid_max_excess"].as_f64().unwrap() <= 1e-6);
    assert!(report["audit"]["pair_metric_max_ratio"].as_f64().unwrap() <= 1.0 + 1e-3);
    assert!(report["audit"]["overshoot_bound"].as_f64().unwrap() >= 1.0);
    for key in [
        "train_seconds",
        "mean_dtw_fraction",
        "spread_fraction",
        "max_end_fraction",
    ] {
        assert!(report[key].as_f64().is_some(), "{key}");
    }
    let identity = report["audit"]["identity_metric_grid_fraction_violating"]
        .as_f64()
        .unwrap();
    assert!((0.0..=1.0).contains(&identity));
    let csv = std::fs::read_to_string(dir.join("reproductions.csv")).unwrap();
    assert!(csv.starts_with("demo,t,x0,x1\n"));
    let demos: std::collections::BTreeSet<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(demos.len(), 7);
    assert!(demos.contains("1") && demos.contains("7"));
    // The same request again comes from the cache, with the same report numbers.
    let second = xtask(&args);
    assert!(second.status.success());
    assert!(String::from_utf8_lossy(&second.stdout).contains("cached"));
    let again: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(again["mean_dtw_fraction"], report["mean_dtw_fraction"]);
    assert_eq!(again["cache_hit"], true);
    // A cached model that no longer reads is retrained, and the run says so (it used to
    // retrain silently); the next run is a plain cache hit again.
    let cached_dir = std::fs::read_dir(cache.join("skill-flow"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    std::fs::write(cached_dir.join("model.safetensors"), b"not tensors").unwrap();
    // (With stderr not a terminal, progress comes as plain lines; every update with
    // SDT_PROGRESS_EVERY=0, the last one at the end.)
    let third = common::xtask_command()
        .args(&args)
        .env("SDT_PROGRESS_EVERY", "0")
        .output()
        .unwrap();
    assert!(third.status.success());
    let err = String::from_utf8_lossy(&third.stderr);
    assert!(
        err.contains("could not be read") && err.contains("retrained it"),
        "{err}"
    );
    assert!(err.contains("flow Sine: 1/20 steps"), "{err}");
    assert!(err.contains("flow Sine: 20/20 steps loss"), "{err}");
    assert!(String::from_utf8_lossy(&third.stdout).contains("trained"));
    let fourth = xtask(&args);
    assert!(String::from_utf8_lossy(&fourth.stdout).contains("cached"));
    assert!(!String::from_utf8_lossy(&fourth.stderr).contains("could not be read"));
}

#[test]
fn lasa_4d_runs_in_four_dimensions_and_bad_requests_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let (cache, out) = (tmp.path().join("cache"), tmp.path().join("out"));
    let mut args = vec![
        "train-skill",
        "--shape",
        "Sine+Angle",
        "--cache",
        cache.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(TINY);
    let o = xtask(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = out.join("Sine+Angle");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["dim"], 4);
    assert_eq!(report["audit"]["grid_fraction_violating"], 0.0);
    let csv = std::fs::read_to_string(dir.join("reproductions.csv")).unwrap();
    assert!(csv.starts_with("demo,t,x0,x1,x2,x3\n"));
    assert!(!dir.join("field.svg").exists());
    for (shape, model, needle) in [("Sine+Nope", "flow", "Nope"), ("Sine+Angle", "ncds", "2-D")] {
        refused(shape, model, &cache, &out, needle);
    }
}

#[test]
fn a_dishwasher_skill_is_learned_in_joint_space_by_both_models_and_bad_names_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let (cache, out) = (tmp.path().join("cache"), tmp.path().join("out"));
    let mut args = vec![
        "train-skill",
        "--shape",
        "dishwasher:move-sine",
        "--cache",
        cache.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(TINY);
    let o = xtask(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = out.join("dishwasher").join("move-sine");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["dim"], 7);
    assert_eq!(report["audit"]["grid_fraction_violating"], 0.0);
    assert!(report["mean_dtw_fraction"].as_f64().unwrap().is_finite());
    let csv = std::fs::read_to_string(dir.join("reproductions.csv")).unwrap();
    assert!(csv.starts_with("demo,t,x0,x1,x2,x3,x4,x5,x6\n"));
    let demos: std::collections::BTreeSet<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(demos.len(), 6);
    refused("dishwasher:nope", "flow", &cache, &out, "move-sine");
    // The NCDS learns it too, in seven dimensions (three epochs here).
    let o = xtask(&[
        "train-skill",
        "--model",
        "ncds",
        "--epochs",
        "3",
        "--shape",
        "dishwasher:move-sine",
        "--cache",
        cache.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(
        (report["dim"].as_u64(), report["model"].as_str()),
        (Some(7), Some("ncds"))
    );
}
