//! Workspace tidiness, run by `cargo test`: the crate layering of `design.md`, no I/O in the
//! compute crates, serialisation kept to the I/O layer, crate docs, and no tracked LASA data.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The layer of each workspace crate: 0 `fields`, 1 the pure compute crates, 2 `eval`,
/// 3 the command line and the workspace tests.
fn layer(name: &str) -> Option<u8> {
    match name {
        "fields" => Some(0),
        "ncds" | "skill-flow" | "sdf-bp" | "sdf-mlp" | "kinematics-panda" | "diffeo-flow"
        | "baselines" | "metrics" => Some(1),
        "eval" => Some(2),
        "xtask" | "tests" => Some(3),
        _ => None,
    }
}

/// Edges between two compute crates that a documented need allows (ARCHITECTURE.md): the robot
/// distance field is one Bernstein field per link; DT reuses the SDT flow.
const ALLOWED_SAME_LAYER: &[(&str, &str)] =
    &[("kinematics-panda", "sdf-bp"), ("baselines", "diffeo-flow")];

/// Crates only the I/O layer and above may use.
const IO_ONLY: &[&str] = &[
    "serde",
    "serde_json",
    "mcap",
    "matrw",
    "zip",
    "csv",
    "tempfile",
    "sha2",
    "safetensors",
    "clap",
    "indicatif",
    "anyhow",
];

struct Package {
    name: String,
    deps: Vec<(String, bool)>, // (name, is a workspace path dependency)
}

fn packages() -> Vec<Package> {
    let out = Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(root())
        .output()
        .expect("running cargo metadata");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| Package {
            name: p["name"].as_str().unwrap().to_string(),
            deps: p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .map(|d| {
                    (
                        d["name"].as_str().unwrap().to_string(),
                        d["path"].is_string(),
                    )
                })
                .collect(),
        })
        .collect()
}

#[test]
fn crate_edges_follow_the_layering() {
    let pkgs = packages();
    let mut problems = Vec::new();
    for p in &pkgs {
        let Some(l) = layer(&p.name) else {
            problems.push(format!(
                "crate `{}` has no layer: add it to tests/tidy.rs and ARCHITECTURE.md",
                p.name
            ));
            continue;
        };
        for (dep, is_path) in &p.deps {
            if *is_path {
                let Some(dl) = layer(dep) else {
                    problems.push(format!(
                        "{} depends on unknown workspace crate {dep}",
                        p.name
                    ));
                    continue;
                };
                let allowed = dl < l
                    || l == 3
                    || ALLOWED_SAME_LAYER.contains(&(p.name.as_str(), dep.as_str()));
                if !allowed {
                    problems.push(format!(
                        "{} (layer {l}) must not depend on {dep} (layer {dl})",
                        p.name
                    ));
                }
            } else if l < 2 && IO_ONLY.contains(&dep.as_str()) {
                problems.push(format!(
                    "{} is a compute crate and must not use {dep}",
                    p.name
                ));
            }
        }
    }
    assert!(
        problems.is_empty(),
        "layering violations:\n{}",
        problems.join("\n")
    );
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn compute_crates_do_no_io_and_read_no_environment_or_clock() {
    let forbidden = [
        "std::fs",
        "std::env",
        "std::time",
        "std::net",
        "std::process",
        "std::io::stdin",
    ];
    let mut problems = Vec::new();
    let crates: BTreeSet<String> = packages().into_iter().map(|p| p.name).collect();
    for name in crates.iter().filter(|n| layer(n).is_some_and(|l| l < 2)) {
        let mut files = Vec::new();
        rust_files(&root().join("crates").join(name).join("src"), &mut files);
        assert!(
            !files.is_empty(),
            "crate {name} has no sources under crates/{name}/src"
        );
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            for (i, line) in text.lines().enumerate() {
                let code = line.split("//").next().unwrap_or("");
                for pat in forbidden {
                    if code.contains(pat) {
                        problems.push(format!("{}:{}: uses {pat}", f.display(), i + 1));
                    }
                }
            }
        }
    }
    assert!(
        problems.is_empty(),
        "I/O below eval:\n{}",
        problems.join("\n")
    );
}

#[test]
fn every_library_crate_has_crate_docs_with_an_example() {
    let mut missing = BTreeMap::new();
    for p in packages() {
        let lib = root().join("crates").join(&p.name).join("src/lib.rs");
        if !lib.exists() {
            continue;
        }
        let text = std::fs::read_to_string(&lib).unwrap();
        if !text.starts_with("//!") {
            missing.insert(p.name.clone(), "no crate-level doc comment");
        } else if !text
            .lines()
            .take_while(|l| l.starts_with("//!"))
            .any(|l| l.contains("```"))
        {
            missing.insert(p.name.clone(), "crate docs have no example");
        }
    }
    assert!(missing.is_empty(), "{missing:?}");
}

#[test]
fn no_lasa_data_is_tracked() {
    let Ok(out) = Command::new("git")
        .args(["ls-files"])
        .current_dir(root())
        .output()
    else {
        return; // not a git checkout (a source archive): nothing can be tracked
    };
    if !out.status.success() {
        return;
    }
    let tracked: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|f| f.ends_with(".mat") || f.ends_with(".whl") || f.starts_with("data/cache/"))
        .map(str::to_string)
        .collect();
    assert!(
        tracked.is_empty(),
        "LASA's licence forbids redistribution; untrack {tracked:?}"
    );
}
