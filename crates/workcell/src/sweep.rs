//! Where the wrist camera looks from during a scan: seeded camera poses along a sweep, each
//! looking at a target, reached by inverse kinematics of the hand.

use fields::Vector;
use kinematics_panda::{ARM_JOINTS, IkConfig, Panda, Pose, orientation};
use nalgebra::{Translation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use scene::kitchen;

use crate::wrist::WristCamera;

/// A straight sweep of camera positions from `from` to `to`, each looking at `target`, with
/// seeded jitter of the position and the viewing direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sweep {
    /// First camera position (base frame, m).
    pub from: Vector3<f64>,
    /// Last camera position.
    pub to: Vector3<f64>,
    /// The point every view is aimed at.
    pub target: Vector3<f64>,
    /// Largest offset of a camera position along each axis (m).
    pub jitter_position: f64,
    /// Largest offset of the aim point along each axis (m).
    pub jitter_target: f64,
    /// Seed of the jitter.
    pub seed: u64,
}

/// One view of a sweep: the arm's configuration and where its camera is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// The configuration.
    pub q: Vector<ARM_JOINTS>,
    /// `world_from_camera` there.
    pub world_from_camera: Pose,
}

impl Sweep {
    /// Across the front of the kitchen's dishwasher, 35 cm in front of it and above the
    /// counter's height, looking at the middle of its open tub.
    pub fn kitchen(seed: u64) -> Self {
        let y = kitchen::DISHWASHER_Y;
        Self {
            from: Vector3::new(0.25, y + 0.30, 0.55),
            to: Vector3::new(0.25, y - 0.15, 0.55),
            target: Vector3::new(
                kitchen::FRONT_X + kitchen::DISHWASHER[1] / 2.0,
                y,
                kitchen::FLOOR_Z + 0.35,
            ),
            jitter_position: 0.03,
            jitter_target: 0.05,
            seed,
        }
    }

    /// `n` views along the sweep (evenly spaced, then jittered), each solved from the previous
    /// one's configuration so the arm moves smoothly; views the arm cannot reach are left out.
    pub fn views(&self, panda: &Panda, camera: &WristCamera, n: usize) -> Vec<View> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let config = IkConfig {
            limit_margin: 0.05,
            ..IkConfig::default()
        };
        let mut start = Vector::<ARM_JOINTS>::from_column_slice(&config.rest);
        let camera_from_link = camera.link_from_camera.inverse();
        let mut views = Vec::new();
        for k in 0..n {
            let s = if n > 1 {
                k as f64 / (n - 1) as f64
            } else {
                0.5
            };
            let mut jitter = |a: f64| {
                Vector3::new(
                    rng.random_range(-a..=a),
                    rng.random_range(-a..=a),
                    rng.random_range(-a..=a),
                )
            };
            let at = self.from + (self.to - self.from) * s + jitter(self.jitter_position);
            let aim = self.target + jitter(self.jitter_target);
            // Image right is the world's −y when looking ahead: the camera's x hint.
            let Some(rotation) = orientation(&(aim - at), &-Vector3::y()) else {
                continue;
            };
            let world_from_camera = Pose::from_parts(Translation3::from(at), rotation);
            let hand = world_from_camera * camera_from_link;
            if let Ok(solved) = panda.inverse_kinematics(camera.link, &hand, &start, &config) {
                start = solved.q;
                views.push(View {
                    q: solved.q,
                    world_from_camera: camera
                        .world_from_camera(&panda.forward_kinematics(&solved.q)),
                });
            }
        }
        views
    }
}
