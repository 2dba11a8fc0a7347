//! The experiments crate's integration tests, in one binary (one link of the whole dependency
//! tree instead of one per file): each module is one former test file.

mod avoid;
mod bench;
mod cdf_data;
mod common;
mod dishwasher_demos;
mod flow_kinds;
mod fuzz_parsers;
mod hilbert;
mod kitchen_reach;
mod lasa;
mod mcap_log;
mod model_file;
mod panda_fk;
mod robot_chain;
mod robot_door;
mod robot_fields;
mod robot_reach;
mod robot_study;
mod scan;
mod sdf_file;
mod skill;
mod skill_flow_sdc;
mod timing;
