//! Shared by the CLI tests: the xtask binary pointed at a synthetic dataset in LASA's layout
//! (written once per test binary), so no test downloads LASA.

use std::path::PathBuf;
use std::process::Command;
use std::sync::OnceLock;

/// The synthetic LASA directory of this test binary.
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

/// `xtask` with `SDT_LASA_DIR` set to [`lasa_dir`].
pub fn xtask_command() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_xtask"));
    c.env("SDT_LASA_DIR", lasa_dir());
    c
}
