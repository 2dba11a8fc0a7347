//! The I/O and composition layer of `sdt`, the only crate below the command line that touches
//! files: it obtains and reads the LASA handwriting dataset, reads and writes trajectory CSVs,
//! scores trajectories with the `metrics` crate and renders the results as JSON and Markdown.
//!
//! Files are written atomically (a temporary file in the target directory, then a rename), so
//! an interrupted run never leaves a half-written result behind. Errors are typed and name the
//! file (and, for CSVs, the line and column) they come from.
//!
//! ```no_run
//! use eval::lasa::{LasaDataset, ensure_lasa};
//! let dir = ensure_lasa(std::path::Path::new("data/cache")).unwrap();
//! let sine = LasaDataset::open(&dir).unwrap().load("sine").unwrap();
//! assert_eq!(sine.name, "Sine");
//! assert_eq!(sine.demos.len(), 7);
//! assert_eq!(sine.demos[0].trajectory.len(), 1000);
//! ```

pub mod avoid;
pub mod bench;
pub mod files;
pub mod flow_file;
pub mod lasa;
pub mod method_audit;
pub mod model_file;
pub mod obstacles;
pub mod panda;
pub mod plot;
pub mod report;
pub mod sdf_file;
pub mod sdf_fit;
pub mod skill;
pub mod skill_model;
pub mod summary;
pub mod timing;
