//! A hinged body that follows the hand (decision 0023, "The door follows the hand"): while
//! OPEN DOOR holds the handle, the door turns with the executed hand, not with the script.
//!
//! The hand grasps the body where its TCP is at the skill's start. At every tracker sample the
//! body takes the hinge angle that brings the grasp point nearest the TCP (the TCP projected
//! onto the grasp point's circle about the hinge), within the joint's lower limit and the
//! angle at which the hand lets go. There the gripper opens: the body stays, and the skill
//! backs off. If the TCP is ever farther than [`GRIP_SLIP`] from the grasp point, the grip has
//! slipped: the body stays where it was and the skill has failed its task.

use anyhow::{Context, Result, bail};
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use scene::{Joint, Scene, SceneState};
use serde::{Deserialize, Serialize};

/// The grip slips when the TCP is farther than this (m) from its grasp point: the fingers
/// close around a 24 mm bar, so a 2 cm offset has left the handle.
pub const GRIP_SLIP: f64 = 0.02;
/// The hand lets go within this angle (rad, 0.06°) of the let-go angle.
pub const LET_GO_TOLERANCE: f64 = 1e-3;

/// A hinged body the hand holds and turns during a skill.
#[derive(Debug, Clone, PartialEq)]
pub struct Follow {
    /// The body's name (a hinge of the kitchen).
    pub body: String,
    /// The angle (rad) at which the hand lets go: the script's last state of the body.
    pub let_go: f64,
}

/// What the followed body did in a rollout.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Followed {
    /// Its angle (rad) at the end.
    pub angle: f64,
    /// The hand let go at the let-go angle (the task done).
    pub released: bool,
    /// The grip slipped before that: the body stayed where it was.
    pub slipped: bool,
    /// The largest distance (m) between the TCP and the grasp point while held.
    pub grip_error: f64,
}

/// The followed body's state during a rollout.
#[derive(Debug, Clone)]
pub struct Follower {
    /// The body's index in the stage's scene.
    body: usize,
    name: String,
    world_from_joint: Isometry3<f64>,
    axis: Unit<Vector3<f64>>,
    /// The grasp point in the body's frame (the joint's at angle 0).
    grasp: Vector3<f64>,
    min: f64,
    let_go: f64,
    state: Followed,
}

impl Follower {
    /// The body of `follow` in `scene` at `state`, grasped where the TCP is (`tcp`, world
    /// frame); an error for a body that is not a hinge or a let-go angle outside
    /// `[angle at the start, upper limit]`.
    pub fn new(
        scene: &Scene,
        state: &SceneState,
        follow: &Follow,
        tcp: &Point3<f64>,
    ) -> Result<Self> {
        let body = scene
            .bodies()
            .iter()
            .position(|b| b.name == follow.body)
            .with_context(|| format!("no body {:?} to follow", follow.body))?;
        let Joint::Hinge { axis, range } = scene.bodies()[body].joint else {
            bail!("the body {:?} to follow is not on a hinge", follow.body);
        };
        let start = state.get(&follow.body).copied().unwrap_or(range.default);
        if !(follow.let_go >= start && follow.let_go <= range.max) {
            bail!(
                "{:?}: the let-go angle {} is outside [{start}, {}]",
                follow.body,
                follow.let_go,
                range.max
            );
        }
        let world_from_body = scene.body_poses(state)?[body];
        let world_from_joint = world_from_body
            * Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&axis, -start),
            );
        let grasp = world_from_body.inverse_transform_point(tcp).coords;
        Ok(Self {
            body,
            name: follow.body.clone(),
            world_from_joint,
            axis,
            grasp,
            min: range.min,
            let_go: follow.let_go,
            state: Followed {
                angle: start,
                released: start >= follow.let_go - LET_GO_TOLERANCE,
                slipped: false,
                grip_error: 0.0,
            },
        })
    }

    /// The body's index in the scene.
    pub fn body(&self) -> usize {
        self.body
    }

    /// What the body did so far.
    pub fn state(&self) -> Followed {
        self.state
    }

    /// `base` with the body at its angle.
    pub fn scene_state(&self, base: &SceneState) -> SceneState {
        let mut s = base.clone();
        s.insert(self.name.clone(), self.state.angle);
        s
    }

    /// The grasp point (world frame) with the body at `angle`.
    pub fn grasp_at(&self, angle: f64) -> Point3<f64> {
        let turn = UnitQuaternion::from_axis_angle(&self.axis, angle);
        self.world_from_joint * Point3::from(turn * self.grasp)
    }

    /// The hinge angle that brings the grasp point nearest `tcp` (not clamped; the angle
    /// between their projections onto the plane normal to the axis).
    pub fn angle_towards(&self, tcp: &Point3<f64>) -> f64 {
        let a = self.axis.into_inner();
        let local = self.world_from_joint.inverse_transform_point(tcp).coords;
        let u = self.grasp - a * a.dot(&self.grasp);
        let v = local - a * a.dot(&local);
        a.dot(&u.cross(&v)).atan2(u.dot(&v))
    }

    /// Moves the body with the hand at `tcp`: whether its angle changed.
    pub fn follow(&mut self, tcp: &Point3<f64>) -> bool {
        if self.state.released || self.state.slipped {
            return false;
        }
        let angle = self.angle_towards(tcp).clamp(self.min, self.let_go);
        let error = (tcp - self.grasp_at(angle)).norm();
        if error.is_nan() || error > GRIP_SLIP {
            self.state.slipped = true;
            return false;
        }
        self.state.grip_error = self.state.grip_error.max(error);
        let released = angle >= self.let_go - LET_GO_TOLERANCE;
        let angle = if released { self.let_go } else { angle };
        let changed = angle != self.state.angle;
        self.state.angle = angle;
        self.state.released = released;
        changed
    }
}
