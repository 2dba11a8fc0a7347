//! Shared by the experiments integration tests: a synthetic dataset in LASA's layout (written
//! once per test binary, no download), and the real dataset for the tests marked `ignore`.

pub mod synthetic;

use std::path::PathBuf;
use std::sync::OnceLock;

/// The synthetic LASA directory of this test binary (`experiments::lasa::write_synthetic`,
/// 1000 samples per demonstration like the real files).
pub fn lasa_dir() -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("lasa-synthetic-{}", env!("CARGO_CRATE_NAME")));
        experiments::lasa::write_synthetic(&dir, 1000).expect("writing the synthetic LASA");
        dir
    })
    .clone()
}

/// The real LASA directory in the workspace cache, downloaded on first use (only the tests
/// run with `--ignored` use it).
pub fn real_lasa_dir() -> PathBuf {
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/cache"));
    experiments::lasa::ensure_lasa(&root).expect("obtaining LASA for the tests")
}
