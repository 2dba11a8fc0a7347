//! Ground truth: the robot as the convex hulls of its collision meshes (convex to about a
//! millimetre, so the hulls are the meshes to that accuracy and penetration depth is exact for
//! them), with held objects, posed at a configuration. Exact signed distances to a set of
//! parry shapes (`Γ_true`, the number every collision claim is checked by), to a point, and
//! rays (what a wrist camera sees of the robot).

use nalgebra::{Point3, Unit, Vector3};
use parry3d_f64::bounding_volume::{Aabb, BoundingVolume};
use parry3d_f64::math::{Pose as PPose, Rotation, Vector as PVec};
use parry3d_f64::query::{self, PointQuery, Ray, RayCast};
use parry3d_f64::shape::{ConvexPolyhedron, Shape, SharedShape};

use crate::error::PandaError;
use crate::geometry::RobotMeshes;
use crate::robot::{LinkId, Pose, Poses};

/// parry's pose of an isometry.
pub fn parry_pose(pose: &Pose) -> PPose {
    let t = pose.translation.vector;
    let r = pose.rotation.quaternion().coords;
    PPose::from_parts(
        PVec::new(t.x, t.y, t.z),
        Rotation::from_xyzw(r.x, r.y, r.z, r.w),
    )
}

fn pvec(v: &Vector3<f64>) -> PVec {
    PVec::new(v.x, v.y, v.z)
}

fn nvec(v: PVec) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// A piece of the robot: a link's hull or a held object (by its index in
/// [`RobotHulls::held`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Piece {
    /// The convex hull of a link's collision mesh.
    Link(LinkId),
    /// A held object.
    Held(usize),
}

/// A convex object rigidly held by a link (a grasped plate): part of the robot for every
/// ground-truth query.
#[derive(Clone)]
pub struct Held {
    /// Name for reports.
    pub name: String,
    /// The carrying link (e.g. `panda_hand`).
    pub link: LinkId,
    /// `link_from_object`.
    pub link_from_object: Pose,
    /// The object's shape in its own frame; convex.
    pub shape: SharedShape,
}

impl std::fmt::Debug for Held {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Held")
            .field("name", &self.name)
            .field("link", &self.link)
            .field("link_from_object", &self.link_from_object)
            .finish_non_exhaustive()
    }
}

/// A hull's boundary as triangles, in its link's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct HullFaces {
    /// The hull's vertices.
    pub vertices: Vec<Vector3<f64>>,
    /// Triangles, as indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
}

/// The plate the robot study carries (the kitchen's, `scene::kitchen::PLATE`: radius 11 cm,
/// 1 cm thick), held by its rim between the fingers: its axis along the hand's y (the
/// fingers close across it) and its centre a radius beyond the TCP along the approach, less
/// the 1 cm of rim the fingers hold.
pub fn held_plate(panda: &crate::Panda) -> Result<Held, PandaError> {
    let hand = panda.link("panda_hand")?;
    let tcp = panda.link("panda_hand_tcp")?;
    let at = panda.forward_kinematics(&nalgebra::SVector::<f64, 7>::zeros());
    let hand_from_tcp = at.get(hand).inverse() * at.get(tcp);
    Ok(Held {
        name: "plate".into(),
        link: hand,
        link_from_object: hand_from_tcp * Pose::translation(0.0, 0.0, PLATE[0] - 0.01),
        // parry's cylinders stand along y: the hand's y, as wanted.
        shape: SharedShape::cylinder(PLATE[1], PLATE[0]),
    })
}

/// The carried plate: radius and half thickness (m).
pub const PLATE: [f64; 2] = [0.11, 0.005];

/// The robot's convex pieces: one hull per link with a collision mesh, and the held objects.
#[derive(Debug, Clone)]
pub struct RobotHulls {
    links: Vec<(LinkId, ConvexPolyhedron)>,
    /// Each hull's boundary as triangles.
    faces: Vec<HullFaces>,
    held: Vec<Held>,
}

impl RobotHulls {
    /// The convex hulls of `meshes`' links.
    pub fn new(meshes: &RobotMeshes) -> Result<Self, PandaError> {
        let links: Vec<(LinkId, ConvexPolyhedron)> = meshes
            .links()
            .iter()
            .map(|m| {
                ConvexPolyhedron::from_convex_hull(m.mesh.vertices())
                    .map(|h| (m.link, h))
                    .ok_or_else(|| PandaError::Mesh(format!("link {} has no hull", m.link.0)))
            })
            .collect::<Result<_, _>>()?;
        let faces = links
            .iter()
            .map(|(_, hull)| {
                let (vertices, triangles) = hull.to_trimesh();
                HullFaces {
                    vertices: vertices.into_iter().map(nvec).collect(),
                    triangles,
                }
            })
            .collect();
        Ok(Self {
            links,
            faces,
            held: Vec::new(),
        })
    }

    /// The links' hulls (link frame).
    pub fn links(&self) -> &[(LinkId, ConvexPolyhedron)] {
        &self.links
    }

    /// The held objects.
    pub fn held(&self) -> &[Held] {
        &self.held
    }

    /// Holds an object; it must be convex (its penetration depth is then exact too) and its
    /// pose finite.
    pub fn hold(&mut self, object: Held) -> Result<(), PandaError> {
        if !object.shape.is_convex() {
            return Err(PandaError::Mesh(format!(
                "held object {:?} is not convex",
                object.name
            )));
        }
        let finite = object
            .link_from_object
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite())
            && object
                .link_from_object
                .rotation
                .coords
                .iter()
                .all(|v| v.is_finite());
        if !finite {
            return Err(PandaError::Mesh(format!(
                "held object {:?} has a non-finite pose",
                object.name
            )));
        }
        self.held.push(object);
        Ok(())
    }

    /// Lets go of every held object.
    pub fn release(&mut self) {
        self.held.clear();
    }

    /// The signed distance from a base-frame point to piece `i` (in [`PosedRobot`]'s order:
    /// the link hulls, then the held objects) placed at `base_from_piece`, and the nearest
    /// point of its surface; without placing the other pieces.
    pub fn piece_point_distance(
        &self,
        i: usize,
        base_from_piece: &Pose,
        x: &Point3<f64>,
    ) -> (f64, Point3<f64>) {
        let shape: &dyn Shape = match i.checked_sub(self.links.len()) {
            None => &self.links[i].1,
            Some(k) => &*self.held[k].shape,
        };
        let q = PVec::new(x.x, x.y, x.z);
        let proj = shape.project_point(&parry_pose(base_from_piece), q, false);
        let d = (proj.point - q).length();
        let c = Point3::new(proj.point.x, proj.point.y, proj.point.z);
        (if proj.is_inside { -d } else { d }, c)
    }

    /// The pose of piece `i` at the robot's `poses`.
    pub fn piece_pose(&self, i: usize, poses: &Poses) -> Pose {
        match i.checked_sub(self.links.len()) {
            None => *poses.get(self.links[i].0),
            Some(k) => poses.get(self.held[k].link) * self.held[k].link_from_object,
        }
    }

    /// The pieces placed at `poses`.
    pub fn posed(&self, poses: &Poses) -> PosedRobot<'_> {
        let mut pieces = Vec::with_capacity(self.links.len() + self.held.len());
        for (k, (link, hull)) in self.links.iter().enumerate() {
            let pose = parry_pose(poses.get(*link));
            pieces.push(Placed {
                piece: Piece::Link(*link),
                aabb: hull.compute_aabb(&pose),
                pose,
                world: *poses.get(*link),
                shape: Shaped::Hull(k),
            });
        }
        for (k, h) in self.held.iter().enumerate() {
            let world = poses.get(h.link) * h.link_from_object;
            let pose = parry_pose(&world);
            pieces.push(Placed {
                piece: Piece::Held(k),
                aabb: h.shape.compute_aabb(&pose),
                pose,
                world,
                shape: Shaped::Held(k),
            });
        }
        PosedRobot {
            hulls: self,
            pieces,
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum Shaped {
    Hull(usize),
    Held(usize),
}

#[derive(Debug, Clone, Copy)]
struct Placed {
    piece: Piece,
    pose: PPose,
    /// The same pose in nalgebra's terms.
    world: Pose,
    aabb: Aabb,
    shape: Shaped,
}

/// Shapes placed in the base frame that the robot is measured against (the scene's parts).
#[derive(Clone)]
pub struct Obstacles {
    items: Vec<(PPose, SharedShape, Aabb)>,
}

impl std::fmt::Debug for Obstacles {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Obstacles")
            .field("len", &self.items.len())
            .finish_non_exhaustive()
    }
}

impl Obstacles {
    /// Obstacles from `(world_from_shape, shape)` pairs, each convex (boxes, balls, capsules,
    /// cylinders), so that their penetration depths are exact.
    pub fn new(items: impl IntoIterator<Item = (PPose, SharedShape)>) -> Result<Self, PandaError> {
        let items = items
            .into_iter()
            .enumerate()
            .map(|(k, (pose, shape))| {
                if shape.is_convex() {
                    let aabb = shape.compute_aabb(&pose);
                    Ok((pose, shape, aabb))
                } else {
                    Err(PandaError::Mesh(format!("obstacle {k} is not convex")))
                }
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { items })
    }

    /// How many there are.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

/// The nearest pair of robot piece and obstacle, with their signed distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clearance {
    /// Signed distance (m): the gap between them, or minus the penetration depth.
    pub distance: f64,
    /// The robot's piece.
    pub piece: Piece,
    /// The obstacle's index.
    pub obstacle: usize,
}

/// The robot's pieces at one configuration.
#[derive(Debug, Clone)]
pub struct PosedRobot<'a> {
    hulls: &'a RobotHulls,
    pieces: Vec<Placed>,
}

/// Signed distance between two convex shapes: the gap, or minus the penetration depth.
fn signed_gap(p1: &PPose, g1: &dyn Shape, p2: &PPose, g2: &dyn Shape) -> f64 {
    let gap = query::distance(p1, g1, p2, g2).map_or(f64::INFINITY, |d| d.distance);
    if gap > 0.0 {
        return gap;
    }
    query::contact(p1, g1, p2, g2, 0.0)
        .ok()
        .flatten()
        .map_or(0.0, |c| c.dist.min(0.0))
}

impl PosedRobot<'_> {
    fn shape(&self, s: Shaped) -> &dyn Shape {
        match s {
            Shaped::Hull(k) => &self.hulls.links[k].1,
            Shaped::Held(k) => &*self.hulls.held[k].shape,
        }
    }

    /// The base-frame bounding box of every piece.
    pub fn boxes(&self) -> impl Iterator<Item = (Piece, Aabb)> + '_ {
        self.pieces.iter().map(|p| (p.piece, p.aabb))
    }

    /// How many pieces there are (links with hulls, then held objects): the indices of
    /// [`PosedRobot::piece`] and [`PosedRobot::cast_ray_piece`], in [`PosedRobot::boxes`]
    /// order.
    pub fn len(&self) -> usize {
        self.pieces.len()
    }

    /// Whether there are no pieces.
    pub fn is_empty(&self) -> bool {
        self.pieces.is_empty()
    }

    /// Piece `i` with the corners of its base-frame bounding box (`min`, `max`).
    pub fn piece(&self, i: usize) -> (Piece, Vector3<f64>, Vector3<f64>) {
        let p = &self.pieces[i];
        (p.piece, nvec(p.aabb.mins), nvec(p.aabb.maxs))
    }

    /// The signed distance from a base-frame point to piece `i` (negative inside it) and the
    /// nearest point of its surface.
    pub fn piece_point_distance(&self, i: usize, x: &Point3<f64>) -> (f64, Point3<f64>) {
        self.hulls.piece_point_distance(i, &self.pieces[i].world, x)
    }

    /// Piece `i`'s pose (`base_from_piece`: its link's, or the held object's).
    pub fn piece_pose(&self, i: usize) -> &Pose {
        &self.pieces[i].world
    }

    /// Piece `i`'s boundary as triangles when it is a link's hull, in its frame
    /// ([`PosedRobot::piece_pose`]); `None` for a held object.
    pub fn hull_faces(&self, i: usize) -> Option<&HullFaces> {
        match self.pieces[i].shape {
            Shaped::Hull(k) => Some(&self.hulls.faces[k]),
            Shaped::Held(_) => None,
        }
    }

    /// The first hit of a base-frame ray on piece `i` within `max`: the distance along the
    /// ray and the outward unit normal there.
    pub fn cast_ray_piece(
        &self,
        i: usize,
        origin: &Vector3<f64>,
        dir: &Unit<Vector3<f64>>,
        max: f64,
    ) -> Option<(f64, Vector3<f64>)> {
        let p = &self.pieces[i];
        let ray = Ray::new(pvec(origin), pvec(dir));
        self.shape(p.shape)
            .cast_ray_and_get_normal(&p.pose, &ray, max, true)
            .map(|hit| (hit.time_of_impact, nvec(hit.normal)))
    }

    /// `Γ_true`: the smallest signed distance between a robot piece and an obstacle, over the
    /// pairs `skip` does not exclude (e.g. the base link and the pedestal it stands on);
    /// `None` when no pair is left. Pairs are visited by the gap between their bounding
    /// boxes, and stop when that gap exceeds the best distance found.
    pub fn clearance(
        &self,
        obstacles: &Obstacles,
        skip: impl Fn(Piece, usize) -> bool,
    ) -> Option<Clearance> {
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (i, p) in self.pieces.iter().enumerate() {
            for (j, (_, _, aabb)) in obstacles.items.iter().enumerate() {
                if !skip(p.piece, j) {
                    pairs.push((aabb_gap(&p.aabb, aabb), i, j));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut best: Option<Clearance> = None;
        for (bound, i, j) in pairs {
            // A box gap is a lower bound on a pair's gap, and says nothing of a depth: pairs
            // whose boxes overlap are all visited while the best is a penetration.
            if best.is_some_and(|b| bound > b.distance.max(0.0)) {
                break;
            }
            let p = &self.pieces[i];
            let (pose, shape, _) = &obstacles.items[j];
            let d = signed_gap(&p.pose, self.shape(p.shape), pose, &**shape);
            if best.is_none_or(|b| d < b.distance) {
                best = Some(Clearance {
                    distance: d,
                    piece: p.piece,
                    obstacle: j,
                });
            }
        }
        best
    }

    /// The signed distance from a base-frame point to the robot (the nearest piece, negative
    /// inside one) and that piece.
    pub fn point_distance(&self, x: &Point3<f64>) -> (f64, Piece) {
        let q = PVec::new(x.x, x.y, x.z);
        let mut best = (f64::INFINITY, Piece::Held(usize::MAX));
        for (i, p) in self.pieces.iter().enumerate() {
            if p.aabb.distance_to_local_point(q, true) > best.0.max(0.0) {
                continue;
            }
            let (d, _) = self.piece_point_distance(i, x);
            if d < best.0 {
                best = (d, p.piece);
            }
        }
        best
    }

    /// Whether a base-frame point is inside the robot (inside some piece: the sign of
    /// [`PosedRobot::point_distance`], `point_distance(x).0 < 0`), asking only the pieces
    /// whose bounding box holds it: much cheaper than the distance when a cloud's points
    /// only need their side.
    pub fn contains(&self, x: &Point3<f64>) -> bool {
        let q = PVec::new(x.x, x.y, x.z);
        self.pieces
            .iter()
            .enumerate()
            .any(|(i, p)| p.aabb.contains_local_point(q) && self.piece_point_distance(i, x).0 < 0.0)
    }

    /// The first hit of a base-frame ray on the robot within `max`: the distance along the ray,
    /// the outward unit normal there and the piece.
    pub fn cast_ray(
        &self,
        origin: &Vector3<f64>,
        dir: &Unit<Vector3<f64>>,
        max: f64,
    ) -> Option<(f64, Vector3<f64>, Piece)> {
        self.cast_ray_among(origin, dir, max, |_| true)
    }

    /// [`PosedRobot::cast_ray`] against the pieces `among` accepts.
    pub fn cast_ray_among(
        &self,
        origin: &Vector3<f64>,
        dir: &Unit<Vector3<f64>>,
        max: f64,
        among: impl Fn(Piece) -> bool,
    ) -> Option<(f64, Vector3<f64>, Piece)> {
        let ray = Ray::new(pvec(origin), pvec(dir));
        let mut best: Option<(f64, Vector3<f64>, Piece)> = None;
        for (i, p) in self
            .pieces
            .iter()
            .enumerate()
            .filter(|(_, p)| among(p.piece))
        {
            let limit = best.map_or(max, |b| b.0);
            if p.aabb.cast_local_ray(&ray, limit, true).is_none() {
                continue;
            }
            if let Some((t, n)) = self.cast_ray_piece(i, origin, dir, limit)
                && best.is_none_or(|b| t < b.0)
            {
                best = Some((t, n, p.piece));
            }
        }
        best
    }
}

/// The gap between two boxes (0 when they overlap): a lower bound on the distance of
/// anything inside them.
fn aabb_gap(a: &Aabb, b: &Aabb) -> f64 {
    if a.intersects(b) {
        return 0.0;
    }
    let below = (b.mins - a.maxs).max(PVec::ZERO);
    let above = (a.mins - b.maxs).max(PVec::ZERO);
    (below + above).length()
}
