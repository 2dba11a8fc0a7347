//! Shared by the experiments integration tests: a synthetic dataset in LASA's layout (written
//! once per test binary, no download), and the real dataset for the tests marked `ignore`.

pub mod synthetic;

mod lasa_fixture;
pub use lasa_fixture::lasa_dir;

use std::path::PathBuf;

/// The real LASA directory in the workspace cache, downloaded on first use (only the tests
/// run with `--ignored` use it).
pub fn real_lasa_dir() -> PathBuf {
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/cache"));
    experiments::lasa::ensure_lasa(&root).expect("obtaining LASA for the tests")
}
