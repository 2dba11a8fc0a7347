//! What `sdt` shows its users, rendered to strings: the benchmark's Markdown tables with the
//! paper's values beside the measured ones, the timing page, the skill and dataset summaries,
//! the metric report of a trajectory pair, and SVG figures of vector fields, scenarios, level
//! sets and metrics. Nothing here opens a file: the I/O layer writes what these functions return
//! (atomically), so every table and figure can be rendered and checked in memory.
//!
//! ```
//! use reports::timing::{TimingCell, markdown};
//! let cell = TimingCell::new("III", "SDC", "GP", 1200.0, Some(2.2));
//! let page = markdown(&[cell]);
//! assert!(page.contains("SDC") && page.contains("2.2"));
//! ```

pub mod avoid;
pub mod cost_model;
pub mod lasa_doc;
pub mod metrics;
pub mod plot;
pub mod robot_chains;
pub mod robot_page;
pub mod robot_study;
pub mod scene_view;
pub mod skill;
pub mod summary;
pub mod tables;
pub mod timing;
