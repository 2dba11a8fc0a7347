//! The kinematic tree of the Panda, built from its URDF: link poses, Jacobians, joint limits.

use fields::Vector;
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::error::PandaError;

/// Actuated joints of the arm.
pub const ARM_JOINTS: usize = 7;
/// Most links a description may have (the Panda URDF has 13).
pub const MAX_LINKS: usize = 16;

/// The vendored URDF (`data/panda/urdf/panda.urdf`, example-robot-data 6.0.0, Apache-2.0).
pub const PANDA_URDF: &str = include_str!("../../../data/panda/urdf/panda.urdf");

/// A rigid transform; `base_from_link` maps link coordinates to base coordinates.
pub type Pose = Isometry3<f64>;

/// The geometric Jacobian of a frame: rows `[v; ω]` (linear velocity of the frame's origin,
/// angular velocity, both in the base frame), one column per arm joint.
pub type Jacobian = nalgebra::SMatrix<f64, 6, ARM_JOINTS>;

/// Index of a link in [`Panda::link_names`] order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LinkId(pub usize);

#[derive(Debug, Clone, PartialEq)]
enum Motion {
    Fixed,
    /// Revolute arm joint `index` about `axis` (joint frame).
    Arm {
        index: usize,
        axis: Unit<Vector3<f64>>,
    },
    /// Prismatic gripper joint driven by the finger opening `s`: displacement
    /// `multiplier · s + offset` along `axis` (URDF mimic).
    Finger {
        axis: Unit<Vector3<f64>>,
        multiplier: f64,
        offset: f64,
    },
}

#[derive(Debug, Clone, PartialEq)]
struct Joint {
    parent: usize,
    child: usize,
    origin: Pose,
    motion: Motion,
}

/// A link's collision mesh: the file name (from the URDF's `package://` path) and its pose in
/// the link frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionMesh {
    /// File name, e.g. `link3.stl`.
    pub file: String,
    /// `link_from_mesh`.
    pub origin: Pose,
}

/// The robot: links, the joint tree in an order where every parent comes first, and limits.
#[derive(Debug, Clone, PartialEq)]
pub struct Panda {
    link_names: Vec<String>,
    collision: Vec<Option<CollisionMesh>>,
    joints: Vec<Joint>,
    arm_names: Vec<String>,
    limits: [[f64; 2]; ARM_JOINTS],
    velocity_limits: [f64; ARM_JOINTS],
    finger_upper: f64,
    finger_opening: f64,
    /// Per link, bit `i` set if arm joint `i` moves it.
    moved_by: Vec<u8>,
}

/// The base-frame poses of every link at one configuration, and the arm joints' axes, as
/// needed by the Jacobians. Fixed size: computing them allocates nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poses {
    base_from_link: [Pose; MAX_LINKS],
    len: usize,
    /// Unit axis of each arm joint, base frame.
    axis: [Vector3<f64>; ARM_JOINTS],
    /// A point on each arm joint's axis (the joint frame's origin), base frame.
    anchor: [Point3<f64>; ARM_JOINTS],
}

impl Poses {
    /// `base_from_link` of a link.
    pub fn get(&self, link: LinkId) -> &Pose {
        &self.base_from_link[link.0]
    }

    /// All links' poses, in [`Panda::link_names`] order.
    pub fn all(&self) -> &[Pose] {
        &self.base_from_link[..self.len]
    }

    /// Unit axis of arm joint `i` in the base frame.
    pub fn joint_axis(&self, i: usize) -> Vector3<f64> {
        self.axis[i]
    }

    /// A point on arm joint `i`'s axis, base frame.
    pub fn joint_anchor(&self, i: usize) -> Point3<f64> {
        self.anchor[i]
    }
}

fn pose_of(p: &urdf_rs::Pose) -> Pose {
    let [x, y, z] = p.xyz.0;
    let [roll, pitch, yaw] = p.rpy.0;
    // URDF: R = Rz(yaw) Ry(pitch) Rx(roll), which is nalgebra's Euler convention.
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

fn unit_axis(joint: &urdf_rs::Joint) -> Result<Unit<Vector3<f64>>, PandaError> {
    let [x, y, z] = joint.axis.xyz.0;
    Unit::try_new(Vector3::new(x, y, z), 1e-12)
        .ok_or_else(|| PandaError::Description(format!("joint {} has a zero axis", joint.name)))
}

fn mesh_file(filename: &str) -> String {
    filename.rsplit('/').next().unwrap_or(filename).to_string()
}

impl Panda {
    /// The Panda of the vendored URDF, fingers open 4 cm each (their upper limit).
    pub fn new() -> Self {
        Self::from_urdf(PANDA_URDF).expect("the vendored URDF is a valid Panda (tested)")
    }

    /// Builds the robot from URDF text: 7 revolute arm joints (in tree order), any fixed
    /// joints, and prismatic gripper joints (driven together by the finger opening, honouring
    /// `mimic`). The collision geometry of a link is its first mesh (a link whose URDF collision
    /// is boxes, like the fingers', uses the mesh of its visual geometry's file name with
    /// `.stl`: see [`CollisionMesh`]).
    pub fn from_urdf(text: &str) -> Result<Self, PandaError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| PandaError::Urdf(e.to_string()))?;
        let n = robot.links.len();
        if n == 0 || n > MAX_LINKS {
            return Err(PandaError::Description(format!(
                "{n} links (supported: 1 to {MAX_LINKS})"
            )));
        }
        let link_names: Vec<String> = robot.links.iter().map(|l| l.name.clone()).collect();
        let index = |name: &str| {
            link_names.iter().position(|l| l == name).ok_or_else(|| {
                PandaError::Description(format!("a joint refers to the unknown link {name:?}"))
            })
        };
        // Parent joint of every link; exactly one root.
        let mut parent_of: Vec<Option<usize>> = vec![None; n];
        for (j, joint) in robot.joints.iter().enumerate() {
            let c = index(&joint.child.link)?;
            if parent_of[c].replace(j).is_some() {
                return Err(PandaError::Description(format!(
                    "link {} has two parent joints",
                    joint.child.link
                )));
            }
            index(&joint.parent.link)?;
        }
        let roots: Vec<usize> = (0..n).filter(|&l| parent_of[l].is_none()).collect();
        if roots.len() != 1 {
            return Err(PandaError::Description(format!(
                "{} root links (need exactly one)",
                roots.len()
            )));
        }
        // Order the joints so that every parent link's pose is known first (breadth first).
        let mut order = Vec::with_capacity(robot.joints.len());
        let mut frontier = vec![roots[0]];
        while let Some(link) = frontier.pop() {
            for (j, joint) in robot.joints.iter().enumerate() {
                if joint.parent.link == link_names[link] {
                    order.push(j);
                    frontier.insert(0, index(&joint.child.link)?);
                }
            }
        }
        if order.len() != robot.joints.len() {
            return Err(PandaError::Description(
                "the joints do not form a tree".into(),
            ));
        }
        let mut joints = Vec::with_capacity(order.len());
        let mut arm_names = Vec::new();
        let mut limits = [[0.0; 2]; ARM_JOINTS];
        let mut velocity_limits = [0.0; ARM_JOINTS];
        let mut finger_upper = f64::INFINITY;
        for &j in &order {
            let joint = &robot.joints[j];
            let motion = match joint.joint_type {
                urdf_rs::JointType::Fixed => Motion::Fixed,
                urdf_rs::JointType::Revolute => {
                    let i = arm_names.len();
                    if i == ARM_JOINTS {
                        return Err(PandaError::Description(format!(
                            "more than {ARM_JOINTS} revolute joints"
                        )));
                    }
                    let (lo, hi) = (joint.limit.lower, joint.limit.upper);
                    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                        return Err(PandaError::Description(format!(
                            "joint {} has limits [{lo}, {hi}]",
                            joint.name
                        )));
                    }
                    limits[i] = [lo, hi];
                    let speed = joint.limit.velocity;
                    if !(speed.is_finite() && speed > 0.0) {
                        return Err(PandaError::Description(format!(
                            "joint {} has velocity limit {speed}",
                            joint.name
                        )));
                    }
                    velocity_limits[i] = speed;
                    arm_names.push(joint.name.clone());
                    Motion::Arm {
                        index: i,
                        axis: unit_axis(joint)?,
                    }
                }
                urdf_rs::JointType::Prismatic => {
                    let (multiplier, offset) = match &joint.mimic {
                        Some(m) => (m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0)),
                        None => {
                            finger_upper = finger_upper.min(joint.limit.upper);
                            (1.0, 0.0)
                        }
                    };
                    Motion::Finger {
                        axis: unit_axis(joint)?,
                        multiplier,
                        offset,
                    }
                }
                ref other => {
                    return Err(PandaError::Description(format!(
                        "joint {} has the unsupported type {other:?}",
                        joint.name
                    )));
                }
            };
            joints.push(Joint {
                parent: index(&joint.parent.link)?,
                child: index(&joint.child.link)?,
                origin: pose_of(&joint.origin),
                motion,
            });
        }
        if arm_names.len() != ARM_JOINTS {
            return Err(PandaError::Description(format!(
                "{} revolute joints (the Panda has {ARM_JOINTS})",
                arm_names.len()
            )));
        }
        if !(finger_upper.is_finite() && finger_upper > 0.0) {
            finger_upper = 0.0;
        }
        let collision = robot
            .links
            .iter()
            .map(|l| {
                let mesh = l.collision.iter().find_map(|c| match &c.geometry {
                    urdf_rs::Geometry::Mesh { filename, .. } => Some(CollisionMesh {
                        file: mesh_file(filename),
                        origin: pose_of(&c.origin),
                    }),
                    _ => None,
                });
                // The fingers' collision is boxes; their visual mesh has a collision twin.
                mesh.or_else(|| {
                    l.visual.iter().find_map(|v| match &v.geometry {
                        urdf_rs::Geometry::Mesh { filename, .. } if !l.collision.is_empty() => {
                            let file = mesh_file(filename);
                            let stem = file.rsplit_once('.').map_or(file.as_str(), |s| s.0);
                            Some(CollisionMesh {
                                file: format!("{stem}.stl"),
                                origin: pose_of(&v.origin),
                            })
                        }
                        _ => None,
                    })
                })
            })
            .collect();
        // Which arm joints move each link.
        let mut moved_by = vec![0u8; n];
        for joint in &joints {
            let mut bits = moved_by[joint.parent];
            if let Motion::Arm { index, .. } = joint.motion {
                bits |= 1 << index;
            }
            moved_by[joint.child] = bits;
        }
        Ok(Self {
            link_names,
            collision,
            joints,
            arm_names,
            limits,
            velocity_limits,
            finger_upper,
            finger_opening: finger_upper,
            moved_by,
        })
    }

    /// Link names, in URDF order ([`LinkId`] indexes this).
    pub fn link_names(&self) -> &[String] {
        &self.link_names
    }

    /// The link of that name.
    pub fn link(&self, name: &str) -> Result<LinkId, PandaError> {
        self.link_names
            .iter()
            .position(|l| l == name)
            .map(LinkId)
            .ok_or_else(|| PandaError::UnknownLink(name.to_string()))
    }

    /// Names of the 7 arm joints, in tree order.
    pub fn joint_names(&self) -> &[String] {
        &self.arm_names
    }

    /// `[lower, upper]` of each arm joint (rad), from the URDF.
    pub fn limits(&self) -> &[[f64; 2]; ARM_JOINTS] {
        &self.limits
    }

    /// The largest speed of each arm joint (rad/s), from the URDF (2.175 for joints 1–4,
    /// 2.61 for 5–7).
    pub fn velocity_limits(&self) -> &[f64; ARM_JOINTS] {
        &self.velocity_limits
    }

    /// A link's collision mesh, if it has one.
    pub fn collision_mesh(&self, link: LinkId) -> Option<&CollisionMesh> {
        self.collision[link.0].as_ref()
    }

    /// The opening of each finger (m).
    pub fn finger_opening(&self) -> f64 {
        self.finger_opening
    }

    /// Sets the opening of each finger (m), within `[0, upper limit]`.
    pub fn set_finger_opening(&mut self, opening: f64) -> Result<(), PandaError> {
        if !(0.0..=self.finger_upper).contains(&opening) {
            return Err(PandaError::FingerOpening {
                value: opening,
                upper: self.finger_upper,
            });
        }
        self.finger_opening = opening;
        Ok(())
    }

    /// Checks a configuration (length, finite values, URDF limits) and returns it as a vector.
    pub fn config(&self, q: &[f64]) -> Result<Vector<ARM_JOINTS>, PandaError> {
        if q.len() != ARM_JOINTS {
            return Err(PandaError::WrongLength {
                expected: ARM_JOINTS,
                actual: q.len(),
            });
        }
        for (i, &v) in q.iter().enumerate() {
            let name = || self.arm_names[i].clone();
            if !v.is_finite() {
                return Err(PandaError::NonFinite {
                    joint: i,
                    name: name(),
                    value: v,
                });
            }
            let [lower, upper] = self.limits[i];
            if v < lower || v > upper {
                return Err(PandaError::OutsideLimits {
                    joint: i,
                    name: name(),
                    value: v,
                    lower,
                    upper,
                });
            }
        }
        Ok(Vector::<ARM_JOINTS>::from_column_slice(q))
    }

    /// Forward kinematics into `out` (no allocation). `q` is not checked against the limits
    /// (use [`Self::config`] for that): the kinematics are defined for any angle.
    pub fn forward_kinematics_into(&self, q: &Vector<ARM_JOINTS>, out: &mut Poses) {
        out.len = self.link_names.len();
        out.base_from_link[..out.len].fill(Pose::identity());
        for joint in &self.joints {
            let base_from_joint = out.base_from_link[joint.parent] * joint.origin;
            out.base_from_link[joint.child] = match &joint.motion {
                Motion::Fixed => base_from_joint,
                Motion::Arm { index, axis } => {
                    out.axis[*index] = base_from_joint.rotation * axis.into_inner();
                    out.anchor[*index] = Point3::from(base_from_joint.translation.vector);
                    base_from_joint * UnitQuaternion::from_axis_angle(axis, q[*index])
                }
                Motion::Finger {
                    axis,
                    multiplier,
                    offset,
                } => {
                    let s = multiplier * self.finger_opening + offset;
                    base_from_joint * Translation3::from(axis.into_inner() * s)
                }
            };
        }
    }

    /// Forward kinematics.
    pub fn forward_kinematics(&self, q: &Vector<ARM_JOINTS>) -> Poses {
        let mut out = Poses {
            base_from_link: [Pose::identity(); MAX_LINKS],
            len: 0,
            axis: [Vector3::zeros(); ARM_JOINTS],
            anchor: [Point3::origin(); ARM_JOINTS],
        };
        self.forward_kinematics_into(q, &mut out);
        out
    }

    /// Whether arm joint `i` moves `link`.
    pub fn moves(&self, i: usize, link: LinkId) -> bool {
        self.moved_by[link.0] & (1 << i) != 0
    }

    /// The geometric Jacobian of the point `point` (base frame) rigidly attached to `link`:
    /// `∂ṗ/∂q̇` in rows 0–2 and the link's angular velocity in rows 3–5.
    pub fn point_jacobian(&self, poses: &Poses, link: LinkId, point: &Point3<f64>) -> Jacobian {
        let mut j = Jacobian::zeros();
        for i in 0..ARM_JOINTS {
            if self.moves(i, link) {
                let z = poses.axis[i];
                let v = z.cross(&(point - poses.anchor[i]));
                j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
                j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
            }
        }
        j
    }

    /// The geometric Jacobian of a link frame's origin.
    pub fn jacobian(&self, poses: &Poses, link: LinkId) -> Jacobian {
        let origin = Point3::from(poses.get(link).translation.vector);
        self.point_jacobian(poses, link, &origin)
    }
}

impl Default for Panda {
    fn default() -> Self {
        Self::new()
    }
}
