//! The exchange formats of `sdt` as pure conversions between bytes (or text) and typed
//! structs: trajectory and point CSVs, the MCAP rollout logs (docs/mcap.md), and the LASA
//! dataset's `.mat` files. Nothing here opens a file, reads the clock or the environment, so
//! every parser can be fed from memory, fuzzed, and reused by a tool that stores bytes its own way
//! (the way the `mcap` crate's sans-io reader works); errors are typed and name what is wrong.
//!
//! ```
//! use formats::trajectory_csv::{parse, render};
//! let file = parse("t,x0,x1\n0,0,0\n1,1,2\n", "example.csv").unwrap();
//! assert_eq!(file.trajectory.len(), 2);
//! assert_eq!(parse(&render(&file), "again").unwrap(), file);
//! let bad = parse("t,x0\n0,nan\n", "bad.csv").unwrap_err();
//! assert_eq!((bad.line, bad.column.as_str()), (2, "x0"));
//! ```

pub mod demo_csv;
pub mod lasa;
pub mod mcap_log;
pub mod points_csv;
pub mod scan_log;
pub mod scene;
pub mod skill_script;
pub mod trajectory_csv;

/// A number for tables: four significant digits, scientific when very small or large.
pub fn fmt(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e5 || v.abs() < 1e-3 {
        format!("{v:.3e}")
    } else {
        let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    }
}
