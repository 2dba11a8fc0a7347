//! The skill script (`docs/skill-script-format.md`): how the demonstrations of one skill of
//! the robot study are scripted, as a careful experimenter would script kinesthetic teaching.
//! The kitchen's state, what the hand holds and touches, timed waypoints of the gripper's TCP
//! and the seeded variation between demonstrations. `formats::skill_script` reads and writes
//! its JSON; `workcell::demos` turns it into joint-space demonstrations.

use crate::format::{PoseSpec, ShapeSpec};
use crate::scene::SceneState;

/// The script format version this build reads and writes.
pub const SKILL_FORMAT_VERSION: u32 = 1;

/// One skill's script.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct SkillScript {
    /// [`SKILL_FORMAT_VERSION`].
    pub version: u32,
    /// The skill's name, as the paper writes it (`PLACE CUP`).
    pub name: String,
    /// What the skill does, in a sentence.
    pub summary: String,
    /// The kitchen's joints during the skill where no waypoint says otherwise (a joint left
    /// out is at its default).
    #[cfg_attr(feature = "serde", serde(default))]
    pub state: SceneState,
    /// Parts taken out of the kitchen for the skill (the place of the object the hand holds).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Vec::is_empty")
    )]
    pub removed: Vec<PartRef>,
    /// Parts the hand grasps or pushes: left out of the clearance.
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Vec::is_empty")
    )]
    pub touches: Vec<PartRef>,
    /// The object the hand holds throughout, if any: part of the robot for the clearance.
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub held: Option<HeldSpec>,
    /// The arm's posture (rad): the inverse kinematics starts from it and is pulled towards
    /// it in the Jacobian's null space, so every demonstration stays on one branch.
    pub posture: [f64; 7],
    /// The TCP's waypoints; the first (at time 0) is where every demonstration starts, the
    /// last its goal.
    pub waypoints: Vec<Waypoint>,
    /// How demonstrations differ from one another.
    pub variation: Variation,
    /// Samples per second of each demonstration.
    pub rate: f64,
    /// How many times the last sample is repeated at the end (the paper repeats it 20 times;
    /// 0 for a skill without a rest, MOVE SINE).
    pub rest_repeats: usize,
}

/// A part of the kitchen, by body and part name.
#[derive(Debug, Clone, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct PartRef {
    /// The body.
    pub body: String,
    /// The part.
    pub part: String,
}

/// An object held by the hand: a convex primitive rigidly attached to the TCP.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct HeldSpec {
    /// Name for reports (`plate`).
    pub name: String,
    /// Its shape (a cylinder along its frame's z, ...), as a scene's parts are written.
    pub shape: ShapeSpec,
    /// Its frame in the TCP's frame.
    pub tcp_from_object: PoseSpec,
}

/// Where the TCP is at one moment.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Waypoint {
    /// Seconds from the start; increasing, the first 0.
    pub time: f64,
    /// The body whose frame the numbers are in, posed at this waypoint's state (`None`: the
    /// robot's base frame): a waypoint on the door's handle moves with the door.
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub frame: Option<String>,
    /// The TCP's position (m).
    pub position: [f64; 3],
    /// The TCP's z axis (the gripper's approach).
    pub approach: [f64; 3],
    /// Where the TCP's x axis should point (made orthogonal to the approach).
    pub x_hint: [f64; 3],
    /// The kitchen's joints at this moment, over the script's `state` (a door the hand pulls
    /// open); between waypoints each joint moves with the same cubic in time as the TCP, and
    /// a joint a waypoint leaves out keeps the value it had (before it is first given, that
    /// first value).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "SceneState::is_empty")
    )]
    pub state: SceneState,
    /// How far (m) this waypoint moves between demonstrations, instead of the variation's
    /// `waypoint_m` (`0` for a waypoint that must be met exactly, such as a grasp).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub vary: Option<f64>,
}

/// The seeded differences between demonstrations.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Variation {
    /// Seed: demonstration `k` draws from its own stream.
    pub seed: u64,
    /// How many demonstrations.
    pub demos: usize,
    /// The start's TCP moves up to this far (m, uniform in a ball) ...
    pub start_m: f64,
    /// ... and turns up to this much (degrees, about a uniform axis).
    pub start_deg: f64,
    /// Each waypoint between the first and the last moves up to this far (m).
    pub waypoint_m: f64,
    /// The goal moves up to this far (m).
    pub goal_m: f64,
    /// The duration is scaled by up to this fraction either way.
    pub time_fraction: f64,
}
