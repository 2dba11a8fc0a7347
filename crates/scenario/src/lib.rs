//! The LASA obstacle scenario of `sdt` as pure computation: a skill (either model) in the scene
//! frame of its shape, one or two obstacles placed on its paths, every method's modulated field
//! (SDC, SDDC, DT, MM, ARPF) over an exact or a learned distance field, and the rollout loop that
//! returns the rollouts, their metrics and their log as data. Nothing here opens a file or reads
//! the clock: a caller that wants step times passes a [`Clock`], so every scenario is
//! reproducible bit for bit and testable without a file system.
//!
//! ```
//! use scenario::obstacles::{ALL_OBSTACLES, ObstacleKind};
//! use scenario::{Clock, NoClock};
//! assert_eq!(ALL_OBSTACLES.len(), 4);
//! assert_eq!(ObstacleKind::parse("circle"), Some(ObstacleKind::Circle));
//! // the clock a test passes: time never moves
//! assert_eq!(NoClock.seconds(), NoClock.seconds());
//! ```

pub mod avoid;
pub mod bench;
pub mod method_audit;
pub mod obstacles;
pub mod skill;

/// Where the scenario reads the time when it measures its own steps (the rollout loop's mean
/// step time, a reproduction's time per velocity evaluation). The I/O layer passes the wall
/// clock; tests pass [`NoClock`].
pub trait Clock: Sync {
    /// Seconds since an origin of the clock's choosing, never decreasing.
    fn seconds(&self) -> f64;
}

/// A clock that never moves: every measured time is zero.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoClock;

impl Clock for NoClock {
    fn seconds(&self) -> f64 {
        0.0
    }
}
