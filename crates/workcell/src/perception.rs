//! The paper's cloud pipeline on the robot: camera points, the robot's own points removed by
//! its learned distance field (`Γ_R > margin`), merged into the voxel map.

use kinematics_panda::{Panda, PosedRobot, Poses, RobotSdf};
use nalgebra::Point3;
use parry3d_f64::bounding_volume::{Aabb, BoundingVolume};
use parry3d_f64::math::Vector as PVec;
use scene::{CloudMap, MergeCounts};

use crate::error::WorkcellError;
use crate::wrist::SEEN_ROBOT;

/// How far beyond the margin a point must be from every piece's box to be kept without asking
/// the learned field (m). There the exact distance exceeds the margin by this much, and the
/// field, whose error within 3 cm of the surface is at most 18 mm and which overestimates
/// beyond (`docs/benchmarks/panda-rdf.md`), keeps the point too.
pub const BOX_SLACK: f64 = 0.03;

/// Keeps a point when the learned robot field (with its attached objects) is beyond `margin`.
/// Points far from every piece's box are kept at once (see [`BOX_SLACK`]): most of a frame is
/// the scene, and the field costs microseconds a point.
#[derive(Debug, Clone)]
pub struct RobotFilter<'a> {
    rdf: &'a RobotSdf,
    panda: &'a Panda,
    poses: &'a Poses,
    margin: f64,
    boxes: Vec<Aabb>,
}

impl<'a> RobotFilter<'a> {
    /// The filter at the robot's `poses` (`robot` the same configuration's pieces, for their
    /// boxes); `margin` (m) finite and non-negative.
    pub fn new(
        rdf: &'a RobotSdf,
        panda: &'a Panda,
        poses: &'a Poses,
        robot: &PosedRobot,
        margin: f64,
    ) -> Result<Self, WorkcellError> {
        if !(margin.is_finite() && margin >= 0.0) {
            return Err(WorkcellError::Margin(margin));
        }
        let grow = margin + BOX_SLACK;
        let boxes = robot.boxes().map(|(_, b)| b.loosened(grow)).collect();
        Ok(Self {
            rdf,
            panda,
            poses,
            margin,
            boxes,
        })
    }

    /// Whether `p` is kept: `Γ_R(p) > margin`, asked of the field only near a piece's box.
    pub fn keep(&self, p: &Point3<f64>) -> bool {
        let q = PVec::new(p.x, p.y, p.z);
        let near = self.boxes.iter().any(|b| b.contains_local_point(q));
        !near || self.learned_keep(p)
    }

    /// Whether the learned field alone keeps `p` (no box test): `Γ_R(p) > margin`, asked as
    /// [`RobotSdf::within`] (only the pieces whose bounds reach the margin are evaluated).
    pub fn learned_keep(&self, p: &Point3<f64>) -> bool {
        !self.rdf.within(self.panda, self.poses, p, self.margin)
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
    /// Removed points farther from the robot than the margin by the exact distance: scene
    /// points lost to the field's error.
    pub wrongly_removed: usize,
    /// The merge.
    pub merge: MergeCounts,
}

/// Filters `points` (world frame) with `filter` and merges the kept ones into `map`: the
/// pipeline's step as it runs on the robot. Returns which points were kept, and the merge.
pub fn filter_and_merge(
    map: &mut CloudMap,
    points: &[(Point3<f64>, u8)],
    filter: &RobotFilter,
) -> (Vec<bool>, MergeCounts) {
    let kept: Vec<bool> = points.iter().map(|(p, _)| filter.keep(p)).collect();
    let mut merge = map.merge(
        points
            .iter()
            .zip(&kept)
            .filter(|(_, k)| **k)
            .map(|((p, _), _)| *p),
        |_| true,
    );
    merge.offered = points.len();
    merge.filtered = kept.iter().filter(|k| !**k).count();
    (kept, merge)
}

/// What the filter did to a frame, judged by what each point saw and by the exact distance to
/// the robot `truth` at `margin` (only a simulation knows these).
pub fn audit_frame(
    points: &[(Point3<f64>, u8)],
    kept: &[bool],
    truth: &PosedRobot,
    margin: f64,
    merge: MergeCounts,
) -> FrameCounts {
    let mut counts = FrameCounts {
        points: points.len(),
        merge,
        ..FrameCounts::default()
    };
    for ((p, seen), k) in points.iter().zip(kept) {
        let robot = *seen == SEEN_ROBOT;
        counts.robot_points += usize::from(robot);
        let exact = truth.point_distance(p).0;
        if *k {
            counts.robot_kept += usize::from(robot);
            counts.within_margin += usize::from(exact < margin);
        } else {
            counts.wrongly_removed += usize::from(exact >= margin);
        }
    }
    counts
}

/// [`filter_and_merge`] then [`audit_frame`].
pub fn merge_frame(
    map: &mut CloudMap,
    points: &[(Point3<f64>, u8)],
    filter: &RobotFilter,
    truth: &PosedRobot,
) -> FrameCounts {
    let (kept, merge) = filter_and_merge(map, points, filter);
    audit_frame(points, &kept, truth, filter.margin, merge)
}
