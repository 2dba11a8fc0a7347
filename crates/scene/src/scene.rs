//! A validated scene: bodies in an order where every parent comes first, their parts as
//! `fields` solids, and the scene posed at a state of its joints as one distance field.

use std::collections::BTreeMap;

use fields::{Capsule, Cuboid, Cylinder, DistanceField, DistanceFieldHessian, Sphere};
use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::Vector as PVec;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy};

use crate::error::SceneError;
use crate::format::{FORMAT_VERSION, JointSpec, PoseSpec, SceneSpec, ShapeSpec};

/// One solid primitive, exact (`fields`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Solid {
    /// A box.
    Box(Cuboid),
    /// A cylinder along z.
    Cylinder(Cylinder),
    /// A capsule along z.
    Capsule(Capsule),
    /// A ball.
    Sphere(Sphere),
}

impl DistanceFieldHessian<3> for Solid {
    fn distance_gradient_hessian(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>, Matrix3<f64>) {
        match self {
            Self::Box(s) => s.distance_gradient_hessian(p),
            Self::Cylinder(s) => s.distance_gradient_hessian(p),
            Self::Capsule(s) => s.distance_gradient_hessian(p),
            Self::Sphere(s) => s.distance_gradient_hessian(p),
        }
    }
}

impl DistanceField<3> for Solid {
    fn distance_and_gradient(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let (d, g, _) = self.distance_gradient_hessian(p);
        (d, g)
    }
}

/// A body's joint, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Joint {
    /// Does not move.
    Fixed,
    /// Turns by its value (rad) about `axis`.
    Hinge {
        /// Unit axis in the joint frame.
        axis: Unit<Vector3<f64>>,
        /// Limits and default.
        range: JointRange,
    },
    /// Moves by its value (m) along `axis`.
    Slide {
        /// Unit direction in the joint frame.
        axis: Unit<Vector3<f64>>,
        /// Limits and default.
        range: JointRange,
    },
}

/// A joint's limits and its value when a state does not set it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointRange {
    /// Lower limit.
    pub min: f64,
    /// Upper limit.
    pub max: f64,
    /// Default value.
    pub default: f64,
}

/// A part of a body: a solid in the body's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    /// Its name, unique within the body.
    pub name: String,
    /// The solid.
    pub solid: Solid,
    /// `body_from_part`.
    pub pose: Isometry3<f64>,
}

/// A body, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Its name.
    pub name: String,
    /// The index of its parent in [`Scene::bodies`] (`None`: the world).
    pub parent: Option<usize>,
    /// `parent_from_joint`.
    pub pose: Isometry3<f64>,
    /// How it moves.
    pub joint: Joint,
    /// Its solids.
    pub parts: Vec<Part>,
}

/// A validated scene. Bodies are stored parents first, so a body's pose follows from the
/// poses computed before it.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    spec: SceneSpec,
    bodies: Vec<Body>,
}

/// Values of the scene's joints by body name (angles in rad, distances in m); a joint not
/// named takes its default.
pub type SceneState = BTreeMap<String, f64>;

fn finite_pose(at: &str, pose: &PoseSpec) -> Result<Isometry3<f64>, SceneError> {
    if !pose.xyz.iter().chain(&pose.rpy).all(|v| v.is_finite()) {
        return Err(SceneError::Value {
            at: format!("{at}.pose"),
            problem: format!("xyz {:?} and rpy {:?} must be finite", pose.xyz, pose.rpy),
        });
    }
    Ok(pose.isometry())
}

impl Solid {
    /// The solid of a primitive's description (e.g. an object the robot holds), checked as
    /// a scene's parts are: `at` names it in the error.
    pub fn from_spec(at: &str, shape: &ShapeSpec) -> Result<Self, SceneError> {
        solid(at, shape)
    }
}

fn solid(at: &str, shape: &ShapeSpec) -> Result<Solid, SceneError> {
    let bad = |e: fields::GeometryError| SceneError::Value {
        at: format!("{at}.shape"),
        problem: e.to_string(),
    };
    Ok(match *shape {
        ShapeSpec::Box { half_extents } => {
            Solid::Box(Cuboid::new(Vector3::from(half_extents)).map_err(bad)?)
        }
        ShapeSpec::Cylinder {
            radius,
            half_height,
        } => Solid::Cylinder(Cylinder::new(radius, half_height).map_err(bad)?),
        ShapeSpec::Capsule {
            radius,
            half_length,
        } => Solid::Capsule(Capsule::new(radius, half_length).map_err(bad)?),
        ShapeSpec::Sphere { radius } => Solid::Sphere(Sphere::new(radius).map_err(bad)?),
    })
}

fn joint(at: &str, spec: &JointSpec) -> Result<Joint, SceneError> {
    let value = |problem: String| SceneError::Value {
        at: format!("{at}.joint"),
        problem,
    };
    let (axis, min, max, default) = match *spec {
        JointSpec::Fixed => return Ok(Joint::Fixed),
        JointSpec::Hinge {
            axis,
            min,
            max,
            default,
        }
        | JointSpec::Slide {
            axis,
            min,
            max,
            default,
        } => (axis, min, max, default),
    };
    let v = Vector3::from(axis);
    let n = v.norm();
    if !(n.is_finite() && n > 1e-9) {
        return Err(value(format!(
            "axis {axis:?} must be a finite non-zero vector"
        )));
    }
    if !(min.is_finite() && max.is_finite() && min <= max) {
        return Err(value(format!(
            "limits [{min}, {max}] must be finite with min ≤ max"
        )));
    }
    if !(default >= min && default <= max) {
        return Err(value(format!(
            "default {default} is outside [{min}, {max}]"
        )));
    }
    let (axis, range) = (Unit::new_normalize(v), JointRange { min, max, default });
    Ok(match spec {
        JointSpec::Hinge { .. } => Joint::Hinge { axis, range },
        _ => Joint::Slide { axis, range },
    })
}

impl Scene {
    /// Validates a description: the version, unique names, parents that exist and form no
    /// cycle, finite poses, positive sizes, joints with a non-zero axis and ordered limits.
    pub fn from_spec(spec: SceneSpec) -> Result<Self, SceneError> {
        if spec.version != FORMAT_VERSION {
            return Err(SceneError::Version {
                found: spec.version,
                supported: FORMAT_VERSION,
            });
        }
        let mut index = BTreeMap::new();
        for (i, b) in spec.bodies.iter().enumerate() {
            if b.name.is_empty() {
                return Err(SceneError::Value {
                    at: format!("body {i}"),
                    problem: "a body needs a name".into(),
                });
            }
            if index.insert(b.name.as_str(), i).is_some() {
                return Err(SceneError::DuplicateName {
                    name: b.name.clone(),
                    within: String::new(),
                });
            }
        }
        // Parents first: repeatedly take the bodies whose parent is placed.
        let mut placed: Vec<Option<usize>> = vec![None; spec.bodies.len()];
        let mut bodies: Vec<Body> = Vec::with_capacity(spec.bodies.len());
        while bodies.len() < spec.bodies.len() {
            let before = bodies.len();
            for (i, b) in spec.bodies.iter().enumerate() {
                if placed[i].is_some() {
                    continue;
                }
                let parent = match &b.parent {
                    None => None,
                    Some(p) => {
                        let &j = index.get(p.as_str()).ok_or_else(|| SceneError::Parent {
                            body: b.name.clone(),
                            problem: format!("parent `{p}` is not a body of the scene"),
                        })?;
                        match placed[j] {
                            Some(k) => Some(k),
                            None => continue,
                        }
                    }
                };
                let mut parts = Vec::with_capacity(b.parts.len());
                let mut names = std::collections::BTreeSet::new();
                for part in &b.parts {
                    let at = format!("{}/{}", b.name, part.name);
                    if !names.insert(part.name.as_str()) {
                        return Err(SceneError::DuplicateName {
                            name: part.name.clone(),
                            within: b.name.clone(),
                        });
                    }
                    parts.push(Part {
                        name: part.name.clone(),
                        solid: solid(&at, &part.shape)?,
                        pose: finite_pose(&at, &part.pose)?,
                    });
                }
                placed[i] = Some(bodies.len());
                bodies.push(Body {
                    name: b.name.clone(),
                    parent,
                    pose: finite_pose(&b.name, &b.pose)?,
                    joint: joint(&b.name, &b.joint)?,
                    parts,
                });
            }
            if bodies.len() == before {
                let stuck = spec
                    .bodies
                    .iter()
                    .zip(&placed)
                    .find(|(_, p)| p.is_none())
                    .map(|(b, _)| b.name.clone())
                    .unwrap_or_default();
                return Err(SceneError::Parent {
                    body: stuck,
                    problem: "its parents form a cycle".into(),
                });
            }
        }
        Ok(Self { spec, bodies })
    }

    /// The description it was read from.
    pub fn spec(&self) -> &SceneSpec {
        &self.spec
    }

    /// The bodies, parents first.
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// The body called `name`.
    pub fn body(&self, name: &str) -> Option<&Body> {
        self.bodies.iter().find(|b| b.name == name)
    }

    /// `world_from_body` of every body (in [`Scene::bodies`] order) at `state`; a value for
    /// a body that does not exist, has no joint, or lies outside the joint's limits is an
    /// error.
    pub fn body_poses(&self, state: &SceneState) -> Result<Vec<Isometry3<f64>>, SceneError> {
        for (name, v) in state {
            let body = self.body(name).ok_or_else(|| SceneError::State {
                body: name.clone(),
                problem: "no such body".into(),
            })?;
            match body.joint {
                Joint::Fixed => {
                    return Err(SceneError::State {
                        body: name.clone(),
                        problem: "the body is fixed".into(),
                    });
                }
                Joint::Hinge { range, .. } | Joint::Slide { range, .. } => {
                    if !(*v >= range.min && *v <= range.max) {
                        return Err(SceneError::State {
                            body: name.clone(),
                            problem: format!("{v} is outside [{}, {}]", range.min, range.max),
                        });
                    }
                }
            }
        }
        let mut poses: Vec<Isometry3<f64>> = Vec::with_capacity(self.bodies.len());
        for b in &self.bodies {
            let base = b.parent.map_or_else(Isometry3::identity, |p| poses[p]) * b.pose;
            let motion = match b.joint {
                Joint::Fixed => Isometry3::identity(),
                Joint::Hinge { axis, range } => {
                    let q = state.get(&b.name).copied().unwrap_or(range.default);
                    Isometry3::from_parts(
                        Translation3::identity(),
                        UnitQuaternion::from_axis_angle(&axis, q),
                    )
                }
                Joint::Slide { axis, range } => {
                    let s = state.get(&b.name).copied().unwrap_or(range.default);
                    Isometry3::from_parts(
                        Translation3::from(axis.into_inner() * s),
                        UnitQuaternion::identity(),
                    )
                }
            };
            poses.push(base * motion);
        }
        Ok(poses)
    }

    /// The scene at `state` as one distance field.
    pub fn posed(&self, state: &SceneState) -> Result<PosedScene, SceneError> {
        let poses = self.body_poses(state)?;
        let parts = self
            .bodies
            .iter()
            .zip(&poses)
            .enumerate()
            .flat_map(|(i, (b, pose))| {
                b.parts.iter().map(move |p| PosedPart {
                    body: i,
                    world_from_part: pose * p.pose,
                    solid: p.solid,
                })
            })
            .collect();
        Ok(PosedScene::new(parts))
    }
}

/// A distance with its gradient and Hessian.
pub type Jet = (f64, Vector3<f64>, Matrix3<f64>);

/// One solid placed in the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosedPart {
    /// Its body's index in [`Scene::bodies`].
    pub body: usize,
    /// `world_from_part`.
    pub world_from_part: Isometry3<f64>,
    /// The solid.
    pub solid: Solid,
}

impl PosedPart {
    /// The part's signed distance at a world point, with world gradient and Hessian.
    pub fn distance_gradient_hessian(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>, Matrix3<f64>) {
        let local = self
            .world_from_part
            .inverse_transform_point(&nalgebra::Point3::from(*p));
        let (d, g, h) = self.solid.distance_gradient_hessian(&local.coords);
        let r = self.world_from_part.rotation.to_rotation_matrix();
        (d, r * g, r.matrix() * h * r.matrix().transpose())
    }
}

/// A scene at one state of its joints: the exact signed distance of the union of its solids
/// (the minimum over parts; where two parts are equally near, the first), with the gradient
/// and Hessian of the nearest part, and a bounding-volume hierarchy of the parts for rays.
#[derive(Debug, Clone)]
pub struct PosedScene {
    parts: Vec<PosedPart>,
    bvh: parry3d_f64::partitioning::Bvh,
}

impl PosedScene {
    /// The scene of these placed parts.
    pub fn new(parts: Vec<PosedPart>) -> Self {
        let bvh = hierarchy(&parts);
        Self { parts, bvh }
    }

    pub(crate) fn bvh(&self) -> &parry3d_f64::partitioning::Bvh {
        &self.bvh
    }

    /// Every placed part.
    pub fn parts(&self) -> &[PosedPart] {
        &self.parts
    }

    /// The nearest part to `p` (its index in [`PosedScene::parts`]) with its distance,
    /// gradient and Hessian; `None` for a scene without parts. `only` restricts the search to
    /// one body (by index).
    pub fn nearest(&self, p: &Vector3<f64>, only: Option<usize>) -> Option<(usize, Jet)> {
        let mut best: Option<(usize, Jet)> = None;
        for (k, part) in self.parts.iter().enumerate() {
            if only.is_some_and(|b| b != part.body) {
                continue;
            }
            let jet = part.distance_gradient_hessian(p);
            if best.as_ref().is_none_or(|(_, b)| jet.0 < b.0) {
                best = Some((k, jet));
            }
        }
        best
    }

    /// One body's distance at `p` (`+∞` for a body without parts).
    pub fn body_distance(&self, body: usize, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        self.nearest(p, Some(body))
            .map_or((f64::INFINITY, Vector3::zeros()), |(_, (d, g, _))| (d, g))
    }
}

impl Solid {
    /// Half the extents of the solid's bounding box in its own frame.
    pub(crate) fn local_half_extents(&self) -> Vector3<f64> {
        match self {
            Self::Box(b) => b.half_extents(),
            Self::Sphere(s) => Vector3::repeat(s.radius()),
            Self::Capsule(c) => Vector3::new(c.radius(), c.radius(), c.half_length() + c.radius()),
            Self::Cylinder(c) => Vector3::new(c.radius(), c.radius(), c.half_height()),
        }
    }
}

impl PosedPart {
    /// The part's bounding box in the world: its local box turned (`|R| h`) and moved.
    fn world_aabb(&self) -> Aabb {
        let r = self.world_from_part.rotation.to_rotation_matrix();
        let half = r.matrix().abs() * self.solid.local_half_extents();
        let c = self.world_from_part.translation.vector;
        Aabb::new(
            PVec::new(c.x - half.x, c.y - half.y, c.z - half.z),
            PVec::new(c.x + half.x, c.y + half.y, c.z + half.z),
        )
    }
}

/// A bounding-volume hierarchy (parry's) over the parts' world boxes.
fn hierarchy(parts: &[PosedPart]) -> Bvh {
    let boxes: Vec<Aabb> = parts.iter().map(PosedPart::world_aabb).collect();
    Bvh::from_leaves(BvhBuildStrategy::default(), &boxes)
}

impl DistanceFieldHessian<3> for PosedScene {
    fn distance_gradient_hessian(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>, Matrix3<f64>) {
        self.nearest(p, None).map_or(
            (f64::INFINITY, Vector3::zeros(), Matrix3::zeros()),
            |(_, j)| j,
        )
    }
}

impl DistanceField<3> for PosedScene {
    fn distance_and_gradient(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let (d, g, _) = self.distance_gradient_hessian(p);
        (d, g)
    }
}
