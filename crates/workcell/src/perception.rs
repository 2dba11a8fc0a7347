//! The paper's cloud pipeline on the robot: camera points, the robot's own points removed by
//! its learned distance field (`Γ_R > margin`), merged into the voxel map.

use kinematics_panda::{Panda, PosedRobot, Poses, RobotSdf};
use nalgebra::Point3;
use scene::{CloudMap, MergeCounts};

use crate::error::WorkcellError;
use crate::wrist::SEEN_ROBOT;

/// Keeps a point when the learned robot field (with its attached objects) is beyond `margin`.
#[derive(Debug, Clone, Copy)]
pub struct RobotFilter<'a> {
    rdf: &'a RobotSdf,
    panda: &'a Panda,
    poses: &'a Poses,
    margin: f64,
}

impl<'a> RobotFilter<'a> {
    /// The filter at the robot's `poses`; `margin` (m) finite and non-negative.
    pub fn new(
        rdf: &'a RobotSdf,
        panda: &'a Panda,
        poses: &'a Poses,
        margin: f64,
    ) -> Result<Self, WorkcellError> {
        if !(margin.is_finite() && margin >= 0.0) {
            return Err(WorkcellError::Margin(margin));
        }
        Ok(Self {
            rdf,
            panda,
            poses,
            margin,
        })
    }

    /// Whether `p` is kept: `Γ_R(p) > margin`.
    pub fn keep(&self, p: &Point3<f64>) -> bool {
        self.rdf.query(self.panda, self.poses, p).distance > self.margin
    }
}

/// What one frame did to the map, and how much of the robot got through.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameCounts {
    /// Pixels with a depth.
    pub points: usize,
    /// Of those, the ones that saw the robot (known only in simulation).
    pub robot_points: usize,
    /// Robot points the filter kept (leaked into the map's input).
    pub robot_kept: usize,
    /// Kept points closer to the robot than the margin by the exact distance (to the hulls).
    pub within_margin: usize,
    /// The merge.
    pub merge: MergeCounts,
}

/// Filters `points` (world frame, with what each saw) with `filter` and merges them into
/// `map`; counts the leaks against the exact robot `truth`.
pub fn merge_frame(
    map: &mut CloudMap,
    points: &[(Point3<f64>, u8)],
    filter: &RobotFilter,
    truth: &PosedRobot,
) -> FrameCounts {
    let mut counts = FrameCounts {
        points: points.len(),
        ..FrameCounts::default()
    };
    let kept: Vec<bool> = points.iter().map(|(p, _)| filter.keep(p)).collect();
    for ((p, seen), k) in points.iter().zip(&kept) {
        let robot = *seen == SEEN_ROBOT;
        counts.robot_points += usize::from(robot);
        if *k {
            counts.robot_kept += usize::from(robot);
            counts.within_margin += usize::from(truth.point_distance(p).0 < filter.margin);
        }
    }
    counts.merge = map.merge(
        points
            .iter()
            .zip(&kept)
            .filter(|(_, k)| **k)
            .map(|((p, _), _)| *p),
        |_| true,
    );
    counts.merge.offered = points.len();
    counts.merge.filtered = kept.iter().filter(|k| !**k).count();
    counts
}
