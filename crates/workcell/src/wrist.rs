//! The depth camera on the Panda's hand, seeing the scene and the robot's own pieces.

use kinematics_panda::{LinkId, Panda, Pose, PosedRobot, Poses};
use nalgebra::{Translation3, UnitQuaternion};
use scene::{DepthCamera, DepthImage, PosedScene, RayTarget};

use crate::error::WorkcellError;

/// `seen` value of a pixel that saw the scene.
pub const SEEN_SCENE: u8 = 0;
/// `seen` value of a pixel that saw the robot (a link or what it holds).
pub const SEEN_ROBOT: u8 = 1;

/// The default mount in the `panda_hand` frame: 7 cm to the side of the hand along its x axis
/// and 4 cm behind the flange, looking along the approach axis (the hand's z), so the fingers
/// and the hand's edge appear in the image at valid depths, as on the real robot.
pub fn default_mount() -> Pose {
    Pose::from_parts(
        Translation3::new(0.07, 0.0, -0.04),
        UnitQuaternion::identity(),
    )
}

/// A depth camera on a robot link.
#[derive(Debug, Clone, PartialEq)]
pub struct WristCamera {
    /// The camera.
    pub camera: DepthCamera,
    /// The link it is mounted on.
    pub link: LinkId,
    /// `link_from_camera`.
    pub link_from_camera: Pose,
}

impl WristCamera {
    /// A D435 (full resolution, its noise with `seed`) on `panda_hand` at [`default_mount`].
    pub fn d435(panda: &Panda, seed: u64) -> Result<Self, WorkcellError> {
        Ok(Self {
            camera: DepthCamera::d435(seed),
            link: panda.link("panda_hand")?,
            link_from_camera: default_mount(),
        })
    }

    /// The camera's pose at the robot's `poses`.
    pub fn world_from_camera(&self, poses: &Poses) -> Pose {
        poses.get(self.link) * self.link_from_camera
    }

    /// One frame at the robot's `poses` of the scene and the robot (`seen` is [`SEEN_SCENE`]
    /// or [`SEEN_ROBOT`]).
    pub fn render(
        &self,
        poses: &Poses,
        scene: &PosedScene,
        robot: &PosedRobot,
        frame: u64,
    ) -> Result<DepthImage, WorkcellError> {
        let robot_target =
            |o: &_, d: &_, max: f64| robot.cast_ray(o, d, max).map(|(t, n, _)| (t, n));
        let targets: [&dyn RayTarget; 2] = [scene, &robot_target];
        Ok(self
            .camera
            .render(&self.world_from_camera(poses), &targets, frame)?)
    }
}
