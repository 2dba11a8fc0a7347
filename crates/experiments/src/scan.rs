//! `cargo xtask scene`: the wrist camera scans a scene from seeded views along a sweep; each
//! frame is filtered of the robot's points with the learned robot field and merged into the
//! 2 cm voxel map. Every step is timed and counted, and the leaks are measured against the
//! exact robot at margins 0 and the chosen one. Writes the scene, the merged cloud, a Foxglove
//! MCAP and a picture.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use formats::scan_log::{self, Entity, Pose as LogPose, Primitive, ScanFrame, ScanLog, Transform};
use kinematics_panda::{ARM_JOINTS, Panda, Pose, RobotHulls, RobotMeshes, RobotSdf};
use nalgebra::Point3;
use scene::{CloudMap, DepthCamera, Intrinsics, PosedScene, Scene, SceneState, Solid, VOXEL};
use serde::Serialize;
use workcell::{
    RobotFilter, SEEN_ROBOT, SceneTruth, Sweep, WristCamera, audit_frame, filter_and_merge,
};

/// What to scan and how.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanOptions {
    /// The door's angle (rad); `None` leaves every joint at the scene's default.
    pub door: Option<f64>,
    /// Views asked for along the sweep.
    pub poses: usize,
    /// The camera's noise model on (D435-like) or exact depths.
    pub noise: bool,
    /// Seed of the sweep's jitter and of the noise.
    pub seed: u64,
    /// The filter's margin (m).
    pub margin: f64,
    /// Decimation of the 848 × 480 image (1: full, 4: 212 × 120).
    pub decimation: usize,
}

impl Default for ScanOptions {
    /// The open door, 8 views, noise on, seed 0, a 1.5 cm margin, full resolution.
    fn default() -> Self {
        Self {
            door: Some(scene::kitchen::DOOR_MAX),
            poses: 8,
            noise: true,
            seed: 0,
            margin: 0.015,
            decimation: 1,
        }
    }
}

/// One frame of the scan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameReport {
    /// The configuration (rad).
    pub q: [f64; ARM_JOINTS],
    /// The camera's position (m, base frame).
    pub camera: [f64; 3],
    /// `Γ_true` there (m).
    pub gamma_true: f64,
    /// Pixels with a depth.
    pub points: usize,
    /// Of those, on the robot.
    pub robot_points: usize,
    /// Robot points the filter kept at margin 0.
    pub robot_kept_at_zero: usize,
    /// Robot points the filter kept at the chosen margin.
    pub robot_kept: usize,
    /// Kept points within the chosen margin of the robot by the exact distance.
    pub within_margin: usize,
    /// Removed points beyond the chosen margin of the robot by the exact distance.
    pub wrongly_removed: usize,
    /// Voxels new to the map.
    pub new_cells: usize,
    /// Points in the map after the frame.
    pub map_points: usize,
    /// Time to render the frame (ms).
    pub render_ms: f64,
    /// Time to filter and merge it (ms).
    pub filter_merge_ms: f64,
}

/// The scan's report (`report.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScanReport {
    /// The options, as given.
    pub options: BTreeMap<String, String>,
    /// Image size.
    pub resolution: [usize; 2],
    /// Views the arm reached of those asked for.
    pub views: usize,
    /// Per frame.
    pub frames: Vec<FrameReport>,
    /// Points in the merged cloud.
    pub cloud_points: usize,
    /// Largest `|scene distance|` of a merged point (m): about 1e-9 without noise.
    pub surface_error_max: f64,
    /// Time to build the k-d tree over the merged cloud (ms).
    pub tree_ms: f64,
    /// Mean time of one nearest-point query (µs).
    pub nearest_us: f64,
    /// Robot points over all frames.
    pub robot_points: usize,
    /// Of those kept at margin 0 and at the chosen margin.
    pub robot_kept: [usize; 2],
    /// Points removed beyond the chosen margin of the robot (exact distance), over all frames.
    pub wrongly_removed: usize,
}

/// A finished scan.
#[derive(Debug, Clone)]
pub struct Scanned {
    /// The report.
    pub report: ScanReport,
    /// The merged cloud (base frame).
    pub cloud: Vec<Point3<f64>>,
    /// The Foxglove log.
    pub log: ScanLog,
    /// The picture.
    pub svg: String,
}

/// A pose as the logs write it.
pub(crate) fn log_pose(p: &Pose) -> LogPose {
    let t = p.translation.vector;
    let r = p.rotation.quaternion().coords;
    LogPose {
        position: [t.x, t.y, t.z],
        orientation: [r.x, r.y, r.z, r.w],
    }
}

/// A solid at `pose` as Foxglove primitives: a box as a cube, a ball, a cylinder along z, a
/// capsule as a cylinder and two balls.
pub(crate) fn solid_primitives(solid: &Solid, pose: &Pose) -> Vec<Primitive> {
    let at = log_pose(pose);
    match solid {
        Solid::Box(b) => vec![Primitive::Cube {
            pose: at,
            size: (b.half_extents() * 2.0).into(),
        }],
        Solid::Sphere(s) => vec![Primitive::Sphere {
            pose: at,
            diameter: 2.0 * s.radius(),
        }],
        Solid::Cylinder(c) => vec![Primitive::Cylinder {
            pose: at,
            diameter: 2.0 * c.radius(),
            height: 2.0 * c.half_height(),
        }],
        Solid::Capsule(c) => {
            let mut prims = vec![Primitive::Cylinder {
                pose: at,
                diameter: 2.0 * c.radius(),
                height: 2.0 * c.half_length(),
            }];
            for end in [-1.0, 1.0] {
                let cap = pose * nalgebra::Translation3::new(0.0, 0.0, end * c.half_length());
                prims.push(Primitive::Sphere {
                    pose: log_pose(&cap),
                    diameter: 2.0 * c.radius(),
                });
            }
            prims
        }
    }
}

/// The scene's bodies as Foxglove entities (world frame), one per body.
pub(crate) fn scene_entities(scene: &Scene, posed: &PosedScene) -> Vec<Entity> {
    let mut entities: Vec<Entity> = scene
        .bodies()
        .iter()
        .map(|b| Entity {
            id: format!("scene/{}", b.name),
            frame: scan_log::WORLD.into(),
            color: [0.75, 0.72, 0.68, 0.5],
            primitives: Vec::new(),
        })
        .collect();
    for part in posed.parts() {
        entities[part.body]
            .primitives
            .extend(solid_primitives(&part.solid, &part.world_from_part));
    }
    entities
}

/// The robot's link meshes as Foxglove entities, each in its link's frame.
pub(crate) fn robot_entities(panda: &Panda, meshes: &RobotMeshes) -> Vec<Entity> {
    meshes
        .links()
        .iter()
        .map(|m| Entity {
            id: format!("robot/{}", panda.link_names()[m.link.0]),
            frame: panda.link_names()[m.link.0].clone(),
            color: [0.95, 0.95, 0.97, 1.0],
            primitives: vec![Primitive::Triangles {
                points: m.triangles().flatten().map(|p| p.coords.into()).collect(),
            }],
        })
        .collect()
}

/// `world` → every link of the Panda at `poses`, as the logs' transforms.
pub(crate) fn link_transforms(panda: &Panda, poses: &kinematics_panda::Poses) -> Vec<Transform> {
    poses
        .all()
        .iter()
        .zip(panda.link_names())
        .map(|(p, name)| Transform {
            parent: scan_log::WORLD.into(),
            child: name.clone(),
            pose: log_pose(p),
        })
        .collect()
}

pub(crate) fn coords(points: impl IntoIterator<Item = Point3<f64>>) -> Vec<[f64; 3]> {
    points.into_iter().map(|p| p.coords.into()).collect()
}

/// Scans `scene` with the robot field `rdf`; `progress(done, total)` after each view.
pub fn scan(
    scene: &Scene,
    rdf: &RobotSdf,
    options: &ScanOptions,
    mut progress: impl FnMut(usize, usize),
) -> Result<Scanned> {
    let panda = Panda::new();
    let meshes = RobotMeshes::new(&panda)?;
    let hulls = RobotHulls::new(&meshes)?;
    let state = match options.door {
        Some(angle) => SceneState::from([("door".to_string(), angle)]),
        None => SceneState::new(),
    };
    let posed = scene.posed(&state).context("posing the scene")?;
    let base = panda.link("panda_link0")?;
    let truth = SceneTruth::new(scene, &posed, &[base])?;
    let mut camera = WristCamera::d435(&panda, options.seed)?;
    camera.camera = DepthCamera {
        intrinsics: Intrinsics::d435().decimated(options.decimation)?,
        noise: camera.camera.noise.filter(|_| options.noise),
        ..camera.camera
    };
    let views = Sweep::kitchen(options.seed).views(&panda, &camera, options.poses);
    let self_view = camera.self_view(&panda, &hulls)?;
    let mut map = CloudMap::new(VOXEL).context("the voxel size")?;
    let mut frames = Vec::new();
    let mut log_frames = Vec::new();
    for (k, view) in views.iter().enumerate() {
        let poses = panda.forward_kinematics(&view.q);
        let robot = hulls.posed(&poses);
        let start = Instant::now();
        let image =
            camera.render_with_self(&panda, &poses, &posed, &robot, &self_view, k as u64)?;
        let render_ms = start.elapsed().as_secs_f64() * 1e3;
        let points = image.points(&view.world_from_camera);
        // Leaks at margin 0: the robot's points that filter would keep.
        let at_zero = RobotFilter::new(rdf, &panda, &poses, &robot, 0.0)?;
        let robot_kept_at_zero = points
            .iter()
            .filter(|(p, seen)| *seen == SEEN_ROBOT && at_zero.keep(p))
            .count();
        let filter = RobotFilter::new(rdf, &panda, &poses, &robot, options.margin)?;
        let start = Instant::now();
        let (kept, merge) = filter_and_merge(&mut map, &points, &filter);
        let filter_merge_ms = start.elapsed().as_secs_f64() * 1e3;
        let counts = audit_frame(&points, &kept, &robot, options.margin, merge);
        let gamma_true = truth
            .clearance(&robot)
            .map_or(f64::INFINITY, |c| c.distance);
        frames.push(FrameReport {
            q: view.q.into(),
            camera: view.world_from_camera.translation.vector.into(),
            gamma_true,
            points: counts.points,
            robot_points: counts.robot_points,
            robot_kept_at_zero,
            robot_kept: counts.robot_kept,
            within_margin: counts.within_margin,
            wrongly_removed: counts.wrongly_removed,
            new_cells: counts.merge.new_cells,
            map_points: map.len(),
            render_ms,
            filter_merge_ms,
        });
        let mut transforms = link_transforms(&panda, &poses);
        transforms.push(Transform {
            parent: scan_log::WORLD.into(),
            child: "camera".into(),
            pose: log_pose(&view.world_from_camera),
        });
        log_frames.push(ScanFrame {
            t: k as f64,
            transforms,
            points: coords(points.iter().map(|(p, _)| *p)),
            merged: coords(map.points()),
            entities: Vec::new(),
            record: None,
        });
        progress(k + 1, views.len());
    }
    let cloud = map.points();
    let start = Instant::now();
    let tree = map.tree();
    let tree_ms = start.elapsed().as_secs_f64() * 1e3;
    let nearest_us = tree.as_ref().map_or(0.0, |tree| {
        let queries: Vec<Point3<f64>> = frames
            .iter()
            .map(|f| Point3::from(f.camera))
            .chain(
                cloud
                    .iter()
                    .step_by(97)
                    .map(|p| p + nalgebra::Vector3::repeat(0.013)),
            )
            .collect();
        let start = Instant::now();
        let mut sum = 0.0;
        for q in &queries {
            sum += tree.nearest(q).1;
        }
        std::hint::black_box(sum);
        start.elapsed().as_secs_f64() * 1e6 / queries.len() as f64
    });
    let surface_error_max = cloud
        .iter()
        .map(|p| fields::DistanceField::distance(&posed, &p.coords).abs())
        .fold(0.0, f64::max);
    let robot_points = frames.iter().map(|f| f.robot_points).sum();
    let robot_kept = [
        frames.iter().map(|f| f.robot_kept_at_zero).sum(),
        frames.iter().map(|f| f.robot_kept).sum(),
    ];
    let wrongly_removed = frames.iter().map(|f| f.wrongly_removed).sum();
    let mut described = BTreeMap::new();
    described.insert(
        "door".into(),
        options.door.map_or("default".into(), |d| d.to_string()),
    );
    described.insert("poses".into(), options.poses.to_string());
    described.insert(
        "noise".into(),
        if options.noise { "on" } else { "off" }.into(),
    );
    described.insert("seed".into(), options.seed.to_string());
    described.insert("margin".into(), options.margin.to_string());
    described.insert("decimation".into(), options.decimation.to_string());
    let mut entities = scene_entities(scene, &posed);
    entities.extend(robot_entities(&panda, &meshes));
    let log = ScanLog {
        metadata: described.clone(),
        entities,
        frames: log_frames,
        records: None,
    };
    let cameras: Vec<Point3<f64>> = frames.iter().map(|f| Point3::from(f.camera)).collect();
    let svg = reports::scene_view::scene_svg(
        &format!(
            "{} merged points (2 cm voxels) from {} views, noise {}",
            cloud.len(),
            frames.len(),
            described["noise"]
        ),
        &posed,
        &cloud,
        &cameras,
    )?;
    let intrinsics = camera.camera.intrinsics;
    Ok(Scanned {
        report: ScanReport {
            options: described,
            resolution: [intrinsics.width, intrinsics.height],
            views: frames.len(),
            frames,
            cloud_points: cloud.len(),
            surface_error_max,
            tree_ms,
            nearest_us,
            robot_points,
            robot_kept,
            wrongly_removed,
        },
        cloud,
        log,
        svg,
    })
}

/// The merged cloud as `x,y,z` rows (m, base frame) under a header.
pub fn cloud_csv(cloud: &[Point3<f64>]) -> String {
    let mut text = String::from("x,y,z\n");
    for p in cloud {
        text.push_str(&format!("{},{},{}\n", p.x, p.y, p.z));
    }
    text
}

/// Writes `out/{scene.json, cloud.csv, scan.mcap, scene.svg, report.json}`, each atomically.
pub fn write_scan(out: &Path, scene: &Scene, scanned: &Scanned) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let write = |name: &str, bytes: &[u8]| {
        crate::files::write_atomic(&out.join(name), bytes)
            .with_context(|| format!("writing {}", out.join(name).display()))
    };
    write(
        "scene.json",
        formats::scene::scene_json(scene.spec()).as_bytes(),
    )?;
    write("cloud.csv", cloud_csv(&scanned.cloud).as_bytes())?;
    write("scan.mcap", &scan_log::encode_scan(&scanned.log)?)?;
    write("scene.svg", scanned.svg.as_bytes())?;
    write(
        "report.json",
        serde_json::to_string_pretty(&scanned.report)?.as_bytes(),
    )
}
