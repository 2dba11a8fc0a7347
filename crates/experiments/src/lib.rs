//! The experiments of `sdt`, and the only library crate that touches files or reads the clock:
//! it obtains the LASA dataset, reads and writes model files, fits or loads skills and distance
//! fields through content-addressed caches, runs the benchmark's jobs resumably and shardably,
//! and times the hot paths. What it computes comes from `scenario`, what it writes from
//! `formats` and `reports`.
//!
//! Files are written atomically (a temporary file in the target directory, then a rename), so
//! an interrupted run never leaves a half-written result behind. Errors are typed and name the
//! file (and, for CSVs, the line and column) they come from.
//!
//! ```no_run
//! use experiments::lasa::{LasaDataset, ensure_lasa};
//! let dir = ensure_lasa(std::path::Path::new("data/cache")).unwrap();
//! let sine = LasaDataset::open(&dir).unwrap().load("sine").unwrap();
//! assert_eq!(sine.name, "Sine");
//! assert_eq!(sine.demos.len(), 7);
//! assert_eq!(sine.demos[0].trajectory.len(), 1000);
//! ```

pub mod bench;
pub mod cache;
pub mod cdf;
pub mod dishwasher;
pub mod files;
pub mod flow_file;
pub mod lasa;
pub mod model_file;
pub mod panda;
pub mod robot_study;
pub mod scan;
pub mod sdf_file;
pub mod sdf_fit;
pub mod skill;
pub mod skill_model;
pub mod timing;

/// The wall clock, for the step times a scenario measures ([`scenario::Clock`]).
#[derive(Debug, Clone, Copy)]
pub struct WallClock(std::time::Instant);

impl WallClock {
    /// A clock whose origin is now.
    pub fn start() -> Self {
        Self(std::time::Instant::now())
    }
}

impl scenario::Clock for WallClock {
    fn seconds(&self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
}
