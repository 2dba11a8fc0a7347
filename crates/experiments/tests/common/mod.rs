//! Shared by the experiments integration tests: the workspace's LASA cache, fetched once if missing.

use std::path::PathBuf;
use std::sync::OnceLock;

/// The LASA directory in the workspace cache (downloading it on first use).
pub fn lasa_dir() -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/cache"));
        experiments::lasa::ensure_lasa(&root).expect("obtaining LASA for the tests")
    })
    .clone()
}
