//! `cargo xtask bench-lasa` refuses bad options, naming them, before it trains or fits anything.

use std::process::Command;

#[test]
fn bad_options_are_named_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let (cache, out) = (tmp.path().join("cache"), tmp.path().join("out"));
    for (bad, needle) in [
        (vec!["--fields", "gp,voxels"], "--fields"),
        (vec!["--solvers", "rk5"], "--solvers"),
        (vec!["--shard", "3/2"], "shard"),
        (vec!["--placements", "0"], "--placements"),
        (vec!["--shapes", "Hexagon"], "Hexagon"),
    ] {
        let mut args = vec![
            "bench-lasa",
            "--cache",
            cache.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(bad);
        let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
            .args(&args)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        // Nothing was trained or fitted into the cache.
        assert!(!cache.join("ncds").exists() && !cache.join("sdf").exists());
    }
    // --merge over an empty directory says there is nothing to merge.
    let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["bench-lasa", "--merge", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("runs"));
}
