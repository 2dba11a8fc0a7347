//! `cargo xtask bench-lasa` refuses bad options, naming them, before it trains or fits anything.

mod common;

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
        let o = common::xtask_command().args(&args).output().unwrap();
        assert!(!o.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        // Nothing was trained or fitted into the cache.
        assert!(!cache.join("ncds").exists() && !cache.join("sdf").exists());
    }
    // --merge over an empty directory says there is nothing to merge.
    let o = common::xtask_command()
        .args(["bench-lasa", "--merge", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("runs"));
}

/// The cluster path (docs/cluster.md): two shards run at once as separate processes, as a job
/// array's tasks would; one is "killed" (half of its runs removed) and rerun, redoing exactly
/// those; their runs/ put together and merged give the single run's results and tables, byte
/// for byte.
#[test]
fn shards_in_separate_processes_merge_to_the_single_run() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    let dir = |name: &str| tmp.path().join(name);
    let bench = |extra: &[&str]| {
        let mut c = common::xtask_command();
        c.args([
            "bench-lasa",
            "--skill",
            "ncds",
            "--epochs",
            "2",
            "--quick",
            "--placements",
            "1",
            "--fields",
            "gp",
            "--cache",
            cache.to_str().unwrap(),
        ])
        .args(extra);
        c
    };
    let ok = |o: std::process::Output| {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let one = dir("one");
    ok(bench(&["--out", one.to_str().unwrap()]).output().unwrap());
    let (s1, s2) = (dir("s1"), dir("s2"));
    let a = bench(&["--shard", "1/2", "--out", s1.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let b = bench(&["--shard", "2/2", "--out", s2.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    ok(a.wait_with_output().unwrap());
    ok(b.wait_with_output().unwrap());
    let runs = |d: &std::path::Path| -> Vec<std::path::PathBuf> {
        let mut v: Vec<_> = std::fs::read_dir(d.join("runs"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        v.sort();
        v
    };
    let (r1, r2) = (runs(&s1), runs(&s2));
    assert!(!r1.is_empty() && !r2.is_empty());
    assert_eq!(r1.len() + r2.len(), runs(&one).len());
    // Shard 2 killed part-way: the runs it had not written yet are missing; the rerun redoes
    // exactly those, to the same bytes.
    let before: Vec<Vec<u8>> = r2.iter().map(|p| std::fs::read(p).unwrap()).collect();
    for p in r2.iter().step_by(2) {
        std::fs::remove_file(p).unwrap();
    }
    ok(bench(&["--shard", "2/2", "--out", s2.to_str().unwrap()])
        .output()
        .unwrap());
    for (p, b) in r2.iter().zip(&before) {
        assert_eq!(&std::fs::read(p).unwrap(), b, "{}", p.display());
    }
    // Merge: the shards' runs/ in one directory.
    let merged = dir("merged");
    std::fs::create_dir_all(merged.join("runs")).unwrap();
    for p in r1.iter().chain(&r2) {
        std::fs::copy(p, merged.join("runs").join(p.file_name().unwrap())).unwrap();
    }
    ok(common::xtask_command()
        .args(["bench-lasa", "--merge", "--out", merged.to_str().unwrap()])
        .output()
        .unwrap());
    for f in ["results.json", "tables.md"] {
        assert_eq!(
            std::fs::read(merged.join(f)).unwrap(),
            std::fs::read(one.join(f)).unwrap(),
            "{f}"
        );
    }
}
