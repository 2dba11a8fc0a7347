//! Workspace tidiness, run by `cargo test`: the crate layering of `ARCHITECTURE.md`, no I/O in the
//! compute crates (read as tokens), serialisation kept to the I/O layer, crate docs, no tracked
//! LASA data, every cited document present, and no source file longer than 800 lines.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The layer of each workspace crate: 0 `fields`, 1 the pure compute crates, 2 the sans-io
/// formats, the workcell (robot and scene together) and the CDF, 3 the scenario (no files, no clock), 4 the reports (rendered to strings), 5 `experiments`,
/// 6 the command line and the workspace tests.
fn layer(name: &str) -> Option<u8> {
    match name {
        "fields" => Some(0),
        "ncds" | "skill-flow" | "sdf-bp" | "sdf-mlp" | "kinematics-panda" | "diffeo-flow"
        | "baselines" | "metrics" | "scene" => Some(1),
        "formats" | "workcell" | "cdf" => Some(2),
        "scenario" => Some(3),
        "reports" => Some(4),
        "experiments" => Some(5),
        "xtask" | "tests" => Some(6),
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
    "base64",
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
                // An optional `serde` (derives behind a feature, the format's code elsewhere)
                // is no I/O of a compute crate: such edges are left out here.
                .filter(|d| !(d["name"] == "serde" && d["optional"] == true))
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
                    || l == 6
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

/// The `.rs` files under `dir` (see [`files_with`]).
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    files_with(dir, &["rs"], out);
}

/// The files under `dir` whose extension is one of `extensions`, skipping hidden directories,
/// `target/` and the git-ignored `cache/`.
fn files_with(dir: &Path, extensions: &[&str], out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        if path.is_dir() {
            if !name.starts_with('.') && name != "target" && name != "cache" {
                files_with(&path, extensions, out);
            }
        } else if path
            .extension()
            .is_some_and(|e| extensions.iter().any(|x| e == *x))
        {
            out.push(path);
        }
    }
}

/// A Rust source reduced to its code tokens: comments, string and character literals are
/// dropped, identifiers and `::` kept whole, every other character a token of its own.
fn code_tokens(text: &str) -> Vec<(usize, String)> {
    let chars: Vec<char> = text.chars().collect();
    let mut tokens = Vec::new();
    let (mut i, mut line) = (0, 1);
    let at = |i: usize| chars.get(i).copied().unwrap_or('\0');
    while i < chars.len() {
        let c = chars[i];
        if c == '\n' {
            line += 1;
            i += 1;
        } else if c == '/' && at(i + 1) == '/' {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            loop {
                if i >= chars.len() {
                    break;
                }
                if chars[i] == '/' && at(i + 1) == '*' {
                    depth += 1;
                    i += 2;
                } else if chars[i] == '*' && at(i + 1) == '/' {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    line += usize::from(chars[i] == '\n');
                    i += 1;
                }
            }
        } else if c == 'r' && (at(i + 1) == '"' || (at(i + 1) == '#' && at(i + 2) != '[')) {
            // a raw string: r"…", r#"…"#
            let mut j = i + 1;
            let mut hashes = 0;
            while at(j) == '#' {
                hashes += 1;
                j += 1;
            }
            j += 1;
            while j < chars.len() {
                if chars[j] == '"' && (0..hashes).all(|h| at(j + 1 + h) == '#') {
                    j += 1 + hashes;
                    break;
                }
                line += usize::from(chars[j] == '\n');
                j += 1;
            }
            i = j;
        } else if c == '"' {
            i += 1;
            while i < chars.len() && chars[i] != '"' {
                if chars[i] == '\\' {
                    i += 1;
                }
                line += usize::from(at(i) == '\n');
                i += 1;
            }
            i += 1;
        } else if c == '\'' && (at(i + 2) == '\'' || at(i + 1) == '\\') {
            // a character literal ('a', '\n'); a lifetime has no closing quote
            i += 2;
            while i < chars.len() && chars[i] != '\'' {
                i += 1;
            }
            i += 1;
        } else if c.is_alphanumeric() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            tokens.push((line, chars[start..i].iter().collect()));
        } else if c == ':' && at(i + 1) == ':' {
            tokens.push((line, "::".into()));
            i += 2;
        } else {
            if !c.is_whitespace() {
                tokens.push((line, c.to_string()));
            }
            i += 1;
        }
    }
    tokens
}

/// The `std` paths a file uses (`std::fs::…`, `use std::{fs, io::{self, stdin}}`, `::std::env`),
/// groups expanded, each with its line.
fn std_modules_used(text: &str) -> Vec<(usize, String)> {
    let tokens = code_tokens(text);
    let mut used = Vec::new();
    for i in 0..tokens.len() {
        if tokens[i].1 == "std" && tokens.get(i + 1).is_some_and(|t| t.1 == "::") {
            paths_at(&tokens, i + 2, "", &mut used);
        }
    }
    used
}

/// The path starting at token `i` (after `prefix`), with a trailing `{…}` group expanded into
/// one path per item; returns the index after the path.
fn paths_at(
    tokens: &[(usize, String)],
    mut i: usize,
    prefix: &str,
    out: &mut Vec<(usize, String)>,
) -> usize {
    let tok = |i: usize| tokens.get(i).map_or("", |t| t.1.as_str());
    let line = tokens.get(i).map_or(0, |t| t.0);
    let mut path = prefix.to_string();
    loop {
        if tok(i) == "{" {
            i += 1;
            while i < tokens.len() && tok(i) != "}" {
                i = paths_at(tokens, i, &path, out);
                while tok(i) == "," {
                    i += 1;
                }
            }
            return i + 1;
        }
        path.push_str(tok(i));
        i += 1;
        if tok(i) != "::" {
            break;
        }
        path.push_str("::");
        i += 1;
    }
    // `as name` renames an item; skip it
    if tok(i) == "as" {
        i += 2;
    }
    out.push((line, path));
    i
}

/// Whether a `std` path reaches files, the environment, the clock, the network, processes or
/// standard input.
fn is_io(path: &str) -> bool {
    let first = path.split("::").next().unwrap_or("");
    matches!(first, "fs" | "env" | "time" | "net" | "process")
        || path.starts_with("io::stdin")
        || path.starts_with("io::Stdin")
}

#[test]
fn the_io_scan_reads_tokens() {
    let text = "use std::{collections::BTreeMap, fs, io::{self, stdin}};\n\
                // std::fs in a comment\n\
                let s = \"std::env in a string\";\n\
                let t = ::std::time::Instant::now();\n\
                let c = '\"'; let p = std::path::Path::new(\"x\");\n";
    let io: Vec<(usize, String)> = std_modules_used(text)
        .into_iter()
        .filter(|(_, p)| is_io(p))
        .collect();
    let expect = |v: &[(usize, &str)]| -> Vec<(usize, String)> {
        v.iter().map(|(l, p)| (*l, p.to_string())).collect()
    };
    assert_eq!(
        io,
        expect(&[(1, "fs"), (1, "io::stdin"), (4, "time::Instant::now")])
    );
    assert_eq!(
        std_modules_used(text),
        expect(&[
            (1, "collections::BTreeMap"),
            (1, "fs"),
            (1, "io::self"),
            (1, "io::stdin"),
            (4, "time::Instant::now"),
            (5, "path::Path::new"),
        ])
    );
}

#[test]
fn compute_crates_do_no_io_and_read_no_environment_or_clock() {
    let mut problems = Vec::new();
    let crates: BTreeSet<String> = packages().into_iter().map(|p| p.name).collect();
    for name in crates.iter().filter(|n| layer(n).is_some_and(|l| l < 5)) {
        let mut files = Vec::new();
        rust_files(&root().join("crates").join(name).join("src"), &mut files);
        assert!(
            !files.is_empty(),
            "crate {name} has no sources under crates/{name}/src"
        );
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            for (line, path) in std_modules_used(&text) {
                if is_io(&path) {
                    problems.push(format!("{}:{line}: uses std::{path}", f.display()));
                }
            }
        }
    }
    assert!(
        problems.is_empty(),
        "I/O below experiments (the compute crates, formats, scenario, reports):\n{}",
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

/// The workspace's own text files: Rust sources and Markdown.
fn text_files(dir: &Path, out: &mut Vec<PathBuf>) {
    files_with(dir, &["rs", "md"], out);
}

/// The citations in a text: `docs/…` paths, `decision NNNN` and `docs/method.md §N`.
fn citations(text: &str) -> Vec<String> {
    let mut cited = Vec::new();
    let is_path = |c: char| c.is_ascii_alphanumeric() || "_-./".contains(c);
    for (start, _) in text.match_indices("docs/") {
        if text[..start].ends_with(|c: char| c.is_ascii_alphanumeric() || c == '/') {
            continue; // part of a longer path, e.g. `../shared/docs/`
        }
        let path: String = text[start..].chars().take_while(|&c| is_path(c)).collect();
        let path = path.trim_end_matches(['.', '/']).to_string();
        let after = &text[start + path.len()..];
        if path.ends_with("method.md")
            && let Some(rest) = after.strip_prefix(" §")
        {
            let section: String = rest.chars().take_while(char::is_ascii_digit).collect();
            if !section.is_empty() {
                cited.push(format!("{path} §{section}"));
            }
        }
        cited.push(path);
    }
    for word in ["decision ", "Decision ", "decisions "] {
        for (start, _) in text.match_indices(word) {
            let number: String = text[start + word.len()..]
                .chars()
                .take_while(char::is_ascii_digit)
                .collect();
            if number.len() == 4 {
                cited.push(format!("decision {number}"));
            }
        }
    }
    cited
}

#[test]
fn every_cited_document_exists() {
    let mut files = Vec::new();
    text_files(&root(), &mut files);
    let decisions: Vec<String> = std::fs::read_dir(root().join("docs/decisions"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let method = std::fs::read_to_string(root().join("docs/method.md")).unwrap();
    let mut missing = Vec::new();
    let mut count = 0;
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for cited in citations(&text) {
            count += 1;
            let found = if let Some(n) = cited.strip_prefix("decision ") {
                decisions.iter().any(|d| d.starts_with(&format!("{n}-")))
            } else if let Some((_, section)) = cited.split_once(" §") {
                method.contains(&format!("\n## {section}. "))
            } else {
                root().join(&cited).exists()
            };
            if !found {
                missing.push(format!(
                    "{}: cites {cited}",
                    f.strip_prefix(root()).unwrap().display()
                ));
            }
        }
    }
    assert!(
        count > 100,
        "only {count} citations found: is the scan broken?"
    );
    assert!(
        missing.is_empty(),
        "cited but not in the repository:\n{}",
        missing.join("\n")
    );
}

#[test]
fn citations_are_read_as_written() {
    let text = "see docs/method.md §3, decision 0008 and docs/benchmarks/lasa.md. \
                Not ../shared/docs/method.md nor decision 12.";
    assert_eq!(
        citations(text),
        [
            "docs/method.md §3",
            "docs/method.md",
            "docs/benchmarks/lasa.md",
            "decision 0008"
        ]
    );
}

/// The longest a source file may grow before it is split along its seams.
const MAX_LINES: usize = 800;

#[test]
fn no_source_file_is_longer_than_800_lines() {
    let mut files = Vec::new();
    text_files(&root(), &mut files);
    let long: Vec<String> = files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "rs"))
        .filter_map(|f| {
            let n = std::fs::read_to_string(f).unwrap().lines().count();
            (n > MAX_LINES)
                .then(|| format!("{} ({n} lines)", f.strip_prefix(root()).unwrap().display()))
        })
        .collect();
    assert!(long.is_empty(), "split these along their seams: {long:?}");
}

/// The top-level module a source file belongs to (`src/a.rs`, `src/a/b.rs` → `a`), `None` for
/// the crate root.
fn top_module(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).ok()?;
    let first = rel
        .components()
        .next()?
        .as_os_str()
        .to_string_lossy()
        .into_owned();
    let name = first.trim_end_matches(".rs").to_string();
    (name != "lib" && name != "main").then_some(name)
}

/// The edges `a → b` between the top-level modules of the crate at `src`: a file of module `a`
/// names `crate::b`.
fn module_edges(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in files {
        let Some(from) = top_module(src, &f) else {
            continue;
        };
        // Unit tests may use any module of their crate: a test of `model` trains one.
        let rel = f.strip_prefix(src).unwrap();
        if rel
            .components()
            .any(|c| c.as_os_str() == "tests" || c.as_os_str() == "tests.rs")
        {
            continue;
        }
        let tokens = without_test_modules(code_tokens(&std::fs::read_to_string(&f).unwrap()));
        let entry = edges.entry(from.clone()).or_default();
        for w in tokens.windows(3) {
            if w[0].1 == "crate" && w[1].1 == "::" && w[2].1 != from {
                let first = w[2].1.chars().next().unwrap_or('A');
                if first.is_lowercase() {
                    entry.insert(w[2].1.clone());
                }
            }
        }
        // `use crate::{a, b::c}` groups
        for (_, path) in crate_paths(&tokens) {
            let head = path.split("::").next().unwrap_or("").to_string();
            if head != from && head.chars().next().is_some_and(char::is_lowercase) {
                entry.insert(head);
            }
        }
    }
    edges
}

/// The tokens outside `#[cfg(test)] mod … { … }` blocks.
fn without_test_modules(tokens: Vec<(usize, String)>) -> Vec<(usize, String)> {
    let text = |i: usize| tokens.get(i).map_or("", |t| t.1.as_str());
    let mut out = Vec::new();
    let mut i = 0;
    while i < tokens.len() {
        let is_test_mod = ["#", "[", "cfg", "(", "test", ")", "]", "mod"]
            .iter()
            .enumerate()
            .all(|(k, t)| text(i + k) == *t)
            && text(i + 9) == "{";
        if is_test_mod {
            let mut depth = 0;
            i += 9;
            while i < tokens.len() {
                match text(i) {
                    "{" => depth += 1,
                    "}" => depth -= 1,
                    _ => {}
                }
                i += 1;
                if depth == 0 {
                    break;
                }
            }
        } else {
            out.push(tokens[i].clone());
            i += 1;
        }
    }
    out
}

/// The paths named through `crate::{…}` groups.
fn crate_paths(tokens: &[(usize, String)]) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for i in 0..tokens.len() {
        if tokens[i].1 == "crate"
            && tokens.get(i + 1).is_some_and(|t| t.1 == "::")
            && tokens.get(i + 2).is_some_and(|t| t.1 == "{")
        {
            paths_at(tokens, i + 2, "", &mut out);
        }
    }
    out
}

/// A cycle through `start` in `edges`, if there is one.
fn cycle_from(edges: &BTreeMap<String, BTreeSet<String>>, start: &str) -> Option<Vec<String>> {
    fn walk(
        edges: &BTreeMap<String, BTreeSet<String>>,
        start: &str,
        at: &str,
        path: &mut Vec<String>,
        seen: &mut BTreeSet<String>,
    ) -> bool {
        for next in edges.get(at).into_iter().flatten() {
            if next == start {
                path.push(next.clone());
                return true;
            }
            if seen.insert(next.clone()) {
                path.push(next.clone());
                if walk(edges, start, next, path, seen) {
                    return true;
                }
                path.pop();
            }
        }
        false
    }
    let mut path = vec![start.to_string()];
    walk(edges, start, start, &mut path, &mut BTreeSet::new()).then_some(path)
}

#[test]
fn no_crate_has_an_import_circle_between_its_modules() {
    let mut circles = BTreeSet::new();
    for p in packages() {
        let dir = if p.name == "xtask" || p.name == "tests" {
            root().join(&p.name)
        } else {
            root().join("crates").join(&p.name)
        };
        let src = dir.join("src");
        if !src.is_dir() {
            continue;
        }
        let edges = module_edges(&src);
        for m in edges.keys() {
            if let Some(c) = cycle_from(&edges, m) {
                // one entry per circle, whichever module it is found from
                let mut key = c[..c.len() - 1].to_vec();
                let first = key.iter().enumerate().min_by_key(|(_, n)| *n).unwrap().0;
                key.rotate_left(first);
                circles.insert(format!("{}: {}", p.name, key.join(" → ")));
            }
        }
    }
    assert!(
        circles.is_empty(),
        "modules that import each other in a circle:\n{}",
        circles.into_iter().collect::<Vec<_>>().join("\n")
    );
}

#[test]
fn the_circle_check_sees_groups_and_paths() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path();
    std::fs::write(src.join("a.rs"), "use crate::{b::X, c};\n").unwrap();
    std::fs::create_dir(src.join("b")).unwrap();
    std::fs::write(src.join("b.rs"), "mod inner;\n").unwrap();
    std::fs::write(src.join("b/inner.rs"), "fn f() { crate::c::g(); }\n").unwrap();
    std::fs::write(
        src.join("c.rs"),
        "// crate::a in a comment\nfn g() {}\n#[cfg(test)]\nmod tests { use crate::a; }\n",
    )
    .unwrap();
    let edges = module_edges(src);
    assert_eq!(cycle_from(&edges, "a"), None);
    std::fs::write(src.join("c.rs"), "fn g() { crate::a::h() }\n").unwrap();
    let edges = module_edges(src);
    assert_eq!(
        cycle_from(&edges, "a"),
        Some(vec!["a".to_string(), "b".into(), "c".into(), "a".into()])
    );
}
