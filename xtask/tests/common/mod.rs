//! Shared by the CLI tests: the xtask binary pointed at a synthetic dataset in LASA's layout
//! (written once per test binary), so no test downloads LASA.

use std::process::Command;

#[path = "../../../crates/experiments/tests/integration/common/lasa_fixture.rs"]
mod lasa_fixture;
pub use lasa_fixture::lasa_dir;

/// `xtask` with `SDT_LASA_DIR` set to [`lasa_dir`].
pub fn xtask_command() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_xtask"));
    c.env("SDT_LASA_DIR", lasa_dir());
    c
}
