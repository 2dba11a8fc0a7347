//! Ground-truth geometry: the posed collision meshes and exact signed distances to them.

use std::io::Cursor;

use nalgebra::Point3;
use parry3d_f64::math::Vector as PVec;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{TriMesh, TriMeshFlags};

use crate::error::PandaError;
use crate::robot::{LinkId, Panda, Poses};

/// The vendored collision meshes (binary STL, `data/panda/meshes/collision/`), by file name.
pub const COLLISION_STL: [(&str, &[u8]); 10] = [
    (
        "link0.stl",
        include_bytes!("../../../data/panda/meshes/collision/link0.stl"),
    ),
    (
        "link1.stl",
        include_bytes!("../../../data/panda/meshes/collision/link1.stl"),
    ),
    (
        "link2.stl",
        include_bytes!("../../../data/panda/meshes/collision/link2.stl"),
    ),
    (
        "link3.stl",
        include_bytes!("../../../data/panda/meshes/collision/link3.stl"),
    ),
    (
        "link4.stl",
        include_bytes!("../../../data/panda/meshes/collision/link4.stl"),
    ),
    (
        "link5.stl",
        include_bytes!("../../../data/panda/meshes/collision/link5.stl"),
    ),
    (
        "link6.stl",
        include_bytes!("../../../data/panda/meshes/collision/link6.stl"),
    ),
    (
        "link7.stl",
        include_bytes!("../../../data/panda/meshes/collision/link7.stl"),
    ),
    (
        "hand.stl",
        include_bytes!("../../../data/panda/meshes/collision/hand.stl"),
    ),
    (
        "finger.stl",
        include_bytes!("../../../data/panda/meshes/collision/finger.stl"),
    ),
];

/// A closed triangle mesh in its link's frame.
#[derive(Clone)]
pub struct LinkMesh {
    /// The link.
    pub link: LinkId,
    /// The mesh, vertices in link coordinates, with pseudo-normals for the inside test.
    pub mesh: TriMesh,
}

impl std::fmt::Debug for LinkMesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkMesh")
            .field("link", &self.link)
            .field("triangles", &self.mesh.indices().len())
            .finish()
    }
}

impl LinkMesh {
    /// Signed distance from a point in link coordinates: negative inside the closed mesh.
    pub fn signed_distance_local(&self, p: &Point3<f64>) -> f64 {
        let q = PVec::new(p.x, p.y, p.z);
        let proj = self.mesh.project_local_point(q, true);
        let d = (proj.point - q).length();
        if proj.is_inside {
            // A solid query inside returns the point itself; measure to the boundary.
            let boundary = self.mesh.project_local_point(q, false);
            -(boundary.point - q).length()
        } else {
            d
        }
    }

    /// Bounding box in link coordinates: `(min, max)`.
    pub fn local_bounds(&self) -> (Point3<f64>, Point3<f64>) {
        let aabb = self.mesh.local_aabb();
        (
            Point3::new(aabb.mins.x, aabb.mins.y, aabb.mins.z),
            Point3::new(aabb.maxs.x, aabb.maxs.y, aabb.maxs.z),
        )
    }

    /// The vertices and triangles (link coordinates), e.g. to sample the surface.
    pub fn triangles(&self) -> impl Iterator<Item = [Point3<f64>; 3]> + '_ {
        let v = self.mesh.vertices();
        self.mesh.indices().iter().map(move |t| {
            t.map(|i| {
                let p = v[i as usize];
                Point3::new(p.x, p.y, p.z)
            })
        })
    }
}

/// The robot's collision geometry: one closed mesh per link that has one.
#[derive(Debug, Clone)]
pub struct RobotMeshes {
    links: Vec<LinkMesh>,
}

fn parse_stl(name: &str, bytes: &[u8]) -> Result<stl_io::IndexedMesh, PandaError> {
    let mesh = stl_io::read_stl(&mut Cursor::new(bytes))
        .map_err(|e| PandaError::Mesh(format!("{name}: {e}")))?;
    mesh.validate()
        .map_err(|e| PandaError::Mesh(format!("{name} is not a closed mesh: {e}")))?;
    Ok(mesh)
}

impl RobotMeshes {
    /// The vendored meshes of `panda`'s links.
    pub fn new(panda: &Panda) -> Result<Self, PandaError> {
        Self::from_stl(panda, &COLLISION_STL)
    }

    /// Meshes from STL bytes by file name (as the URDF names them). Each must be closed
    /// (every edge shared by exactly two triangles), so that inside and outside are defined.
    pub fn from_stl(panda: &Panda, files: &[(&str, &[u8])]) -> Result<Self, PandaError> {
        let mut links = Vec::new();
        for (i, _) in panda.link_names().iter().enumerate() {
            let link = LinkId(i);
            let Some(cm) = panda.collision_mesh(link) else {
                continue;
            };
            let (_, bytes) = files
                .iter()
                .find(|(n, _)| *n == cm.file)
                .ok_or_else(|| PandaError::Mesh(format!("no mesh file {}", cm.file)))?;
            let stl = parse_stl(&cm.file, bytes)?;
            let vertices = stl
                .vertices
                .iter()
                .map(|v| {
                    let p = cm.origin
                        * Point3::new(f64::from(v.0[0]), f64::from(v.0[1]), f64::from(v.0[2]));
                    PVec::new(p.x, p.y, p.z)
                })
                .collect();
            let indices = stl
                .faces
                .iter()
                .map(|f| f.vertices.map(|k| k as u32))
                .collect();
            let mesh = TriMesh::with_flags(
                vertices,
                indices,
                TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES,
            )
            .map_err(|e| PandaError::Mesh(format!("{}: {e}", cm.file)))?;
            links.push(LinkMesh { link, mesh });
        }
        Ok(Self { links })
    }

    /// The per-link meshes.
    pub fn links(&self) -> &[LinkMesh] {
        &self.links
    }

    /// Signed distance from a base-frame point to one link's mesh at `poses`.
    pub fn link_distance(&self, poses: &Poses, mesh: &LinkMesh, x: &Point3<f64>) -> f64 {
        mesh.signed_distance_local(&poses.get(mesh.link).inverse_transform_point(x))
    }

    /// Signed distance from a base-frame point to the whole robot (minimum over links) and the
    /// link that attains it.
    pub fn distance(&self, poses: &Poses, x: &Point3<f64>) -> (f64, LinkId) {
        self.links
            .iter()
            .map(|m| (self.link_distance(poses, m, x), m.link))
            .fold(
                (f64::INFINITY, LinkId(0)),
                |a, b| if b.0 < a.0 { b } else { a },
            )
    }
}
