//! The synthetic LASA directory of a test binary, shared by the experiments' and the CLI's
//! tests (`experiments::lasa::write_synthetic`, written once per binary).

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
