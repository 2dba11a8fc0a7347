//! What a rollout records: the tracker's samples, the control cycles and where each cycle's
//! time went, with the measures read off them.

use anyhow::Result;
use kinematics_panda::{ARM_JOINTS, Panda};
use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use super::Q;

/// One tracker sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// The arm's joints.
    pub q: [f64; ARM_JOINTS],
    /// Their velocities.
    pub qd: [f64; ARM_JOINTS],
    /// `Γ_true` (m).
    pub gamma_true: f64,
}

/// One control cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cycle {
    /// Time at its start (s).
    pub t: f64,
    /// The measured joints.
    pub q: [f64; ARM_JOINTS],
    /// The reference sent.
    pub reference: [f64; ARM_JOINTS],
    /// Points in the map.
    pub map_points: usize,
    /// Of those, in the avoidance cloud (outside the contact zones).
    pub cloud_points: usize,
    /// Robot points of this frame the filter kept.
    pub robot_kept: usize,
    /// The smallest `Γ` the avoidance saw over the period's steps (m over the robot field, rad
    /// over the CDF; `∞` without).
    pub gamma: f64,
    /// The skill's velocity at the measured state, `f_c(q)` (rad/s).
    pub base_velocity: [f64; ARM_JOINTS],
    /// The commanded velocity over the period, `(reference − q)/T` (rad/s).
    pub velocity: [f64; ARM_JOINTS],
    /// Names of the step flags raised during the period.
    pub flags: Vec<String>,
    /// The angle (rad) of a body the hand turns (OPEN DOOR's door) at the cycle's start.
    #[serde(default)]
    pub follow_angle: Option<f64>,
}

/// One rollout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    /// The tracker samples.
    pub samples: Vec<Sample>,
    /// The cycles.
    pub cycles: Vec<Cycle>,
    /// Whether the TCP reached the goal (within [`GOAL_POSITION`](super::GOAL_POSITION) and [`GOAL_ANGLE`](super::GOAL_ANGLE)), with a body the hand turned let go at its angle.
    pub reached: bool,
    /// The TCP's distance from the goal's at the end (m).
    pub goal_error_m: f64,
    /// Its angle from the goal's (rad).
    pub goal_error_rad: f64,
    /// Why the rollout stopped early, if it did (a step that failed).
    pub stopped: Option<String>,
    /// Where each cycle's time went (wall clock; not part of the results, which must not
    /// depend on the machine).
    #[serde(skip)]
    pub timings: Vec<CycleTiming>,
    /// What a body the hand turned did (OPEN DOOR's door), if one followed it.
    #[serde(default)]
    pub followed: Option<super::Followed>,
}

/// Where one cycle's time went (ms, wall clock).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CycleTiming {
    /// Rendering the camera frame.
    pub frame_ms: f64,
    /// Filtering it with the robot field and merging it into the map.
    pub filter_merge_ms: f64,
    /// The avoidance cloud out of the map (and nearest point first's tree).
    pub cloud_ms: f64,
    /// The skill bent over the period (every step of it).
    pub control_ms: f64,
    /// Points in the avoidance cloud.
    pub cloud_points: usize,
}

impl CycleTiming {
    /// Perception and control together: what must fit in the 200 ms period.
    pub fn total_ms(&self) -> f64 {
        self.frame_ms + self.filter_merge_ms + self.cloud_ms + self.control_ms
    }
}

impl Rollout {
    /// The smallest `Γ_true` over the samples (m).
    pub fn d_min_true(&self) -> f64 {
        self.samples
            .iter()
            .map(|s| s.gamma_true)
            .fold(f64::INFINITY, f64::min)
    }

    /// The time of the last sample (s).
    pub fn duration(&self) -> f64 {
        self.samples.last().map_or(0.0, |s| s.t)
    }

    /// The TCP's trajectory at the samples (for RFC and MJ).
    pub fn tcp_trajectory(&self, panda: &Panda) -> Result<fields::Trajectory> {
        let path = self.tcp_path(panda)?;
        let states: Vec<nalgebra::Vector3<f64>> = path.iter().map(|p| p.coords).collect();
        Ok(fields::Trajectory::from_vectors(
            self.samples.iter().map(|s| s.t).collect(),
            &states,
        )?)
    }

    /// VM (32) over the cycles: the mean angle (rad) between the skill's velocity at the
    /// measured state and the commanded one.
    pub fn vm(&self) -> Result<f64> {
        let (base, cmd): (Vec<Q>, Vec<Q>) = self
            .cycles
            .iter()
            .map(|c| (Q::from(c.base_velocity), Q::from(c.velocity)))
            .unzip();
        Ok(metrics::vm(
            &fields::Samples::from_vectors(&base)?,
            &fields::Samples::from_vectors(&cmd)?,
        )?)
    }

    /// The TCP path of the samples.
    pub fn tcp_path(&self, panda: &Panda) -> Result<Vec<Point3<f64>>> {
        let tcp = panda.link("panda_hand_tcp")?;
        Ok(self
            .samples
            .iter()
            .map(|s| {
                Point3::from(
                    panda
                        .forward_kinematics(&Q::from(s.q))
                        .get(tcp)
                        .translation
                        .vector,
                )
            })
            .collect())
    }
}
