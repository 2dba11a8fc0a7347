//! The depth camera on the Panda's hand, seeing the scene and the robot's own pieces.

use fields::Vector;
use kinematics_panda::{
    ARM_JOINTS, HullFaces, IkConfig, LinkId, Panda, Piece, Pose, PosedRobot, Poses, RobotHulls,
};
use nalgebra::{Point3, Unit, Vector3};
use nalgebra::{Translation3, UnitQuaternion};
use scene::{ConvexFaces, DepthCamera, DepthImage, FixedImage, PieceBounds, PosedScene, RayTarget};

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
        let world_from_camera = self.world_from_camera(poses);
        let (raster, rays) = self.robot_layers(&world_from_camera, robot, |_| true)?;
        let targets: [&dyn RayTarget; 2] = [scene, &rays];
        Ok(self
            .camera
            .render_with(&world_from_camera, &targets, &[&raster], frame)?)
    }

    /// The robot's pieces that `among` accepts as the camera sees them from
    /// `world_from_camera`: the link hulls rasterised ([`DepthCamera::convex_image`], exact
    /// for convex pieces), and the rest (held objects, a hull the camera is inside) as a
    /// target for rays.
    pub(crate) fn robot_layers<'r, 'h>(
        &self,
        world_from_camera: &Pose,
        robot: &'r PosedRobot<'h>,
        among: impl Fn(Piece) -> bool,
    ) -> Result<(FixedImage, RobotTarget<'r, 'h>), WorkcellError> {
        let camera_from_world = world_from_camera.inverse();
        // (piece, its vertices in the camera frame, its triangles)
        let mut hulls: Vec<(usize, Vec<Vector3<f64>>, &HullFaces)> = Vec::new();
        let mut rays = Vec::new();
        for i in (0..robot.len()).filter(|i| among(robot.piece(*i).0)) {
            match robot.hull_faces(i) {
                Some(faces) => {
                    let camera_from_piece = camera_from_world * robot.piece_pose(i);
                    let seen = faces
                        .vertices
                        .iter()
                        .map(|v| (camera_from_piece * Point3::from(*v)).coords)
                        .collect();
                    hulls.push((i, seen, faces));
                }
                None => rays.push(i),
            }
        }
        let faces: Vec<ConvexFaces<'_>> = hulls
            .iter()
            .map(|(_, vertices, faces)| ConvexFaces {
                vertices,
                triangles: &faces.triangles,
            })
            .collect();
        let (raster, behind) = self.camera.convex_image(&faces, SEEN_ROBOT)?;
        rays.extend(behind.into_iter().map(|k| hulls[k].0));
        rays.sort_unstable();
        Ok((raster, RobotTarget::of(robot, rays)))
    }
}

/// Some of the robot's pieces as a camera's target: one piece each, in its base-frame box, so
/// a camera casts a pixel's ray only at the pieces whose boxes its tile of the image sees.
#[derive(Debug, Clone)]
pub struct RobotTarget<'r, 'h> {
    robot: &'r PosedRobot<'h>,
    chosen: Vec<(usize, Piece)>,
}

impl<'r, 'h> RobotTarget<'r, 'h> {
    /// The pieces of `robot` that `among` accepts.
    pub fn new(robot: &'r PosedRobot<'h>, among: impl Fn(Piece) -> bool) -> Self {
        let chosen = (0..robot.len()).filter(|i| among(robot.piece(*i).0));
        Self::of(robot, chosen.collect())
    }

    /// The pieces of `robot` of these indices.
    fn of(robot: &'r PosedRobot<'h>, indices: Vec<usize>) -> Self {
        let chosen = indices.into_iter().map(|i| (i, robot.piece(i).0)).collect();
        Self { robot, chosen }
    }
}

impl RayTarget for RobotTarget<'_, '_> {
    fn first_hit(
        &self,
        origin: &Vector3<f64>,
        dir: &Unit<Vector3<f64>>,
        max: f64,
    ) -> Option<(f64, Vector3<f64>)> {
        self.robot
            .cast_ray_among(origin, dir, max, |p| {
                self.chosen.iter().any(|(_, c)| *c == p)
            })
            .map(|(t, n, _)| (t, n))
    }

    fn pieces(&self) -> usize {
        self.chosen.len()
    }

    fn piece_bounds(&self, k: usize) -> Option<PieceBounds> {
        let (_, min, max) = self.robot.piece(self.chosen[k].0);
        Some(PieceBounds::aligned(&min, &max))
    }

    fn piece_hit(
        &self,
        k: usize,
        origin: &Vector3<f64>,
        dir: &Unit<Vector3<f64>>,
        max: f64,
    ) -> Option<(f64, Vector3<f64>)> {
        self.robot
            .cast_ray_piece(self.chosen[k].0, origin, dir, max)
    }
}

/// What the wrist camera sees of the robot's pieces that are rigid with it (the last link, the
/// hand, the fingers at their opening, what the hand holds): the same in every frame, so cast
/// once ([`WristCamera::self_view`]) instead of per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SelfView {
    /// The rigid hulls rasterised, and the rigid pieces cast as rays.
    images: [FixedImage; 2],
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
        let [a, b] = &self.images;
        a.covered() + b.covered()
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
        let world_from_camera = self.world_from_camera(&poses);
        let (raster, rays) =
            self.robot_layers(&world_from_camera, &robot, |p| rigid.contains(&p))?;
        let cast =
            self.camera
                .fixed_image(&world_from_camera, &[&rays as &dyn RayTarget], SEEN_ROBOT)?;
        Ok(SelfView {
            images: [raster, cast],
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
        let world_from_camera = self.world_from_camera(poses);
        let (raster, rays) =
            self.robot_layers(&world_from_camera, robot, |p| !view.rigid.contains(&p))?;
        let targets: [&dyn RayTarget; 2] = [scene, &rays];
        let [rigid_raster, rigid_cast] = &view.images;
        Ok(self.camera.render_with(
            &world_from_camera,
            &targets,
            &[rigid_raster, rigid_cast, &raster],
            frame,
        )?)
    }
}
