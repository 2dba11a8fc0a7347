//! `cargo xtask bench-dishwasher` refuses bad requests before it fits or trains anything: a
//! malformed shard and an output that is not a directory each fail at once, naming the cause.
//! (The study itself is tested in `crates/experiments/tests/integration/robot_study.rs`; a
//! full run trains a 7-D skill and fits the robot field, minutes that a test must not take.)

mod common;

fn refused(args: &[&str], needle: &str) {
    let start = std::time::Instant::now();
    let o = common::xtask_command()
        .arg("bench-dishwasher")
        .args(args)
        .output()
        .unwrap();
    assert!(!o.status.success(), "{args:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(needle), "{args:?}: {err}");
    // Refused before any fitting or training (which take minutes).
    assert!(
        start.elapsed().as_secs() < 30,
        "{args:?} took {:?}",
        start.elapsed()
    );
}

#[test]
fn bad_requests_are_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let out = dir.path().join("out");
    let c = cache.to_str().unwrap();
    let o = out.to_str().unwrap();
    refused(&["--out", o, "--cache", c, "--shard", "3/2"], "shard");
    refused(&["--out", o, "--cache", c, "--shard", "x"], "shard");
    let file = dir.path().join("a-file");
    std::fs::write(&file, "not a directory").unwrap();
    refused(
        &["--out", file.to_str().unwrap(), "--cache", c],
        "cannot write into",
    );
    // Nothing was fitted into the cache.
    assert!(!cache.join("rdf").exists());
}
