//! The depth camera on the Panda's hand, seeing the scene and the robot's own pieces.

use fields::Vector;
use kinematics_panda::{
    ARM_JOINTS, IkConfig, LinkId, Panda, Piece, Pose, PosedRobot, Poses, RobotHulls,
};
use nalgebra::{Translation3, UnitQuaternion};
use scene::{DepthCamera, DepthImage, FixedImage, PosedScene, RayTarget};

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

/// What the wrist camera sees of the robot's pieces that are rigid with it (the last link, the
/// hand, the fingers at their opening, what the hand holds): the same in every frame, so cast
/// once ([`WristCamera::self_view`]) instead of per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SelfView {
    image: FixedImage,
    rigid: Vec<Piece>,
    finger_opening: f64,
}

impl SelfView {
    /// The pieces rigid with the camera.
    pub fn rigid(&self) -> &[Piece] {
        &self.rigid
    }

    /// Pixels that see one of them.
    pub fn covered(&self) -> usize {
        self.image.covered()
    }
}

impl WristCamera {
    /// The camera's view of the pieces rigid with its link (moved by the same arm joints),
    /// cast at the rest posture with `panda`'s finger opening.
    pub fn self_view(&self, panda: &Panda, hulls: &RobotHulls) -> Result<SelfView, WorkcellError> {
        let rigid_link =
            |l: LinkId| (0..ARM_JOINTS).all(|i| panda.moves(i, l) == panda.moves(i, self.link));
        let mut rigid: Vec<Piece> = hulls
            .links()
            .iter()
            .filter(|(l, _)| rigid_link(*l))
            .map(|(l, _)| Piece::Link(*l))
            .collect();
        rigid.extend(
            hulls
                .held()
                .iter()
                .enumerate()
                .filter(|(_, h)| rigid_link(h.link))
                .map(|(k, _)| Piece::Held(k)),
        );
        let rest = Vector::<ARM_JOINTS>::from_column_slice(&IkConfig::default().rest);
        let poses = panda.forward_kinematics(&rest);
        let robot = hulls.posed(&poses);
        let target = |o: &_, d: &_, max: f64| {
            robot
                .cast_ray_among(o, d, max, |p| rigid.contains(&p))
                .map(|(t, n, _)| (t, n))
        };
        let image = self.camera.fixed_image(
            &self.world_from_camera(&poses),
            &[&target as &dyn RayTarget],
            SEEN_ROBOT,
        )?;
        Ok(SelfView {
            image,
            rigid,
            finger_opening: panda.finger_opening(),
        })
    }

    /// [`WristCamera::render`] with the rigid pieces taken from `view`: the same image, cast
    /// against the moving pieces only. `panda` must have the opening `view` was cast with.
    pub fn render_with_self(
        &self,
        panda: &Panda,
        poses: &Poses,
        scene: &PosedScene,
        robot: &PosedRobot,
        view: &SelfView,
        frame: u64,
    ) -> Result<DepthImage, WorkcellError> {
        if panda.finger_opening() != view.finger_opening {
            return Err(WorkcellError::Mismatch(format!(
                "the self view was cast with the fingers {} m open, the robot has {} m",
                view.finger_opening,
                panda.finger_opening()
            )));
        }
        let moving = |o: &_, d: &_, max: f64| {
            robot
                .cast_ray_among(o, d, max, |p| !view.rigid.contains(&p))
                .map(|(t, n, _)| (t, n))
        };
        let targets: [&dyn RayTarget; 2] = [scene, &moving];
        Ok(self.camera.render_with(
            &self.world_from_camera(poses),
            &targets,
            Some(&view.image),
            frame,
        )?)
    }
}
