//! `cargo xtask avoid` end to end on Sine with a barely trained skill (an NCDS of 2 epochs: the
//! default flow skill would train for a minute): the three outputs exist
//! and agree with each other, the second run reuses the cached skill, and bad options fail with
//! a message naming them.

mod common;

fn xtask(args: &[&str]) -> std::process::Output {
    common::xtask_command().args(args).output().unwrap()
}

#[test]
fn avoid_writes_a_log_metrics_and_a_figure_that_agree() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    let out = tmp.path().join("out");
    let args = [
        "avoid",
        "--shape",
        "sine",
        "--obstacle",
        "circle",
        "--at",
        "-27.2,-2.8",
        "--method",
        "sddc",
        "--solver",
        "rk4",
        "--flow-steps",
        "4",
        "--skill",
        "ncds",
        "--epochs",
        "2",
        "--cache",
        cache.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let first = xtask(&args);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    assert!(String::from_utf8_lossy(&first.stderr).contains("trained"));
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let pairs = metrics["pairs"].as_array().unwrap();
    assert_eq!(pairs.len(), 7);
    assert!(
        metrics["units"]
            .as_str()
            .unwrap()
            .starts_with("dataset units (LASA: mm)"),
        "{}",
        metrics["units"]
    );
    assert!(String::from_utf8_lossy(&first.stdout).contains("D_min [dataset units, mm]"));
    assert!(
        String::from_utf8_lossy(&first.stdout).contains("Sine circle at (-27.20, -2.800), size"),
        "{}",
        String::from_utf8_lossy(&first.stdout)
    );
    assert_eq!(
        metrics["config"]["center"],
        serde_json::json!([-27.2, -2.8])
    );
    let log = experiments::files::read_log(&out.join("rollouts.mcap")).unwrap();
    assert_eq!(log.scenario["shape"], "Sine");
    assert_eq!(log.scenario["solver"], "rk4");
    assert_eq!(log.rollouts.len(), 7);
    for (p, r) in pairs.iter().zip(&log.rollouts) {
        let dmin = r
            .modulated
            .iter()
            .filter_map(|s| s.gamma_true)
            .fold(f64::INFINITY, f64::min);
        assert!((dmin - p["dmin"].as_f64().unwrap()).abs() < 1e-9);
        assert_eq!(r.modulated.len() as u64, p["steps"].as_u64().unwrap());
    }
    let svg = std::fs::read_to_string(out.join("field.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.len() > 10_000);
    // The same skill settings again: from the cache, now with the contraction audit.
    let mut with_audit = args.to_vec();
    with_audit.push("--audit");
    let second = xtask(&with_audit);
    assert!(second.status.success());
    assert!(String::from_utf8_lossy(&second.stderr).contains("cached"));
    let audit: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("audit.json")).unwrap()).unwrap();
    assert_eq!(audit["points"], 1600);
    assert_eq!(audit["method"], "SDDC (gp)");
    assert!(audit["own_metric"]["broken"].as_f64().unwrap() >= 0.0);
    assert!(String::from_utf8_lossy(&second.stdout).contains("audit SDDC"));
}

#[test]
fn bad_options_are_named_in_the_error() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    for (bad, needle) in [
        (vec!["--at", "1"], "--at"),
        // Far outside the scene (was: "is the goal inside the obstacle?").
        (vec!["--at", "1e300,0"], "more than 10 × their extent"),
        // Parameters that used to pass without a word.
        (vec!["--size", "1e6"], "larger than Sine's extent"),
        (vec!["--s-grad", "1e6"], "must be at most 1 scene units"),
        (vec!["--t-save", "100"], "must be at most 1 scene units"),
        (vec!["--flow-steps", "100000"], "1 to 1000 steps"),
        // On the goal: refused for SDDC as for SDC (SDDC used to exit 0 and stall).
        (vec!["--method", "sddc", "--at", "0,0"], "reaches the goal"),
        (vec!["--obstacle", "hexagon"], "hexagon"),
        // `all` is fit-sdf's; avoid's list of choices does not offer it.
        (
            vec!["--obstacle", "all"],
            "unknown obstacle `all` (circle, box, triangle or arc)",
        ),
        (vec!["--support", "0.05,2"], "support"),
        (vec!["--method", "dt-hm", "--sdf", "bp"], "dt-hm"),
    ] {
        let mut args = vec![
            "avoid",
            "--skill",
            "ncds",
            "--epochs",
            "1",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(bad);
        args.extend(["--cache", tmp.path().to_str().unwrap()]);
        let o = xtask(&args);
        assert!(!o.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    // An --out that is a file fails before the skill is trained.
    let taken = tmp.path().join("taken");
    std::fs::write(&taken, b"x").unwrap();
    let o = xtask(&[
        "avoid",
        "--skill",
        "ncds",
        "--epochs",
        "1",
        "--cache",
        tmp.path().to_str().unwrap(),
        "--out",
        taken.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("not a directory this run can write into") && !err.contains("skill Sine"),
        "{err}"
    );
}
