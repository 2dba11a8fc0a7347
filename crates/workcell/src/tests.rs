//! The robot in the kitchen: ground truth, the wrist camera's view and the robot filter.

use std::sync::OnceLock;

use fields::{DistanceField, Vector};
use kinematics_panda::{ARM_JOINTS, Panda, Piece, RdfConfig, RobotHulls, RobotMeshes, RobotSdf};
use nalgebra::Point3;
use parry3d_f64::shape::SharedShape;
use scene::{CloudMap, DepthCamera, Intrinsics, PosedScene, Scene, SceneState, VOXEL, kitchen};

use crate::{
    RobotFilter, SEEN_ROBOT, SEEN_SCENE, SceneTruth, WorkcellError, WristCamera, merge_frame,
};

pub(crate) struct Cell {
    pub(crate) panda: Panda,
    pub(crate) hulls: RobotHulls,
    pub(crate) scene: Scene,
    open: PosedScene,
}

/// The Panda, its hulls and the default kitchen (with the door open), made once.
pub(crate) fn cell() -> &'static Cell {
    static CELL: OnceLock<Cell> = OnceLock::new();
    CELL.get_or_init(|| {
        let panda = Panda::new();
        let hulls = RobotHulls::new(&RobotMeshes::new(&panda).unwrap()).unwrap();
        let scene = Scene::from_spec(kitchen::kitchen()).unwrap();
        let open = scene
            .posed(&SceneState::from([("door".to_string(), kitchen::DOOR_MAX)]))
            .unwrap();
        Cell {
            panda,
            hulls,
            scene,
            open,
        }
    })
}

/// A small fit of the robot field, enough to filter with.
fn rdf() -> &'static RobotSdf {
    static FIT: OnceLock<RobotSdf> = OnceLock::new();
    FIT.get_or_init(|| {
        let c = cell();
        let config = RdfConfig {
            n: 8,
            near_samples: 3_000,
            uniform_samples: 1_000,
            ..RdfConfig::default()
        };
        RobotSdf::fit(&RobotMeshes::new(&c.panda).unwrap(), &config, |_, _| {})
            .unwrap()
            .0
    })
}

fn q(values: [f64; ARM_JOINTS]) -> Vector<ARM_JOINTS> {
    cell().panda.config(&values).unwrap()
}

/// Looking down at the open door from above and in front of the dishwasher.
fn over_the_door() -> Vector<ARM_JOINTS> {
    q([-0.8, 0.2, 0.0, -1.9, 0.0, 2.1, 0.0])
}

fn truth(posed: &PosedScene) -> SceneTruth {
    let c = cell();
    let base = c.panda.link("panda_link0").unwrap();
    SceneTruth::new(&c.scene, posed, &[base]).unwrap()
}

#[test]
fn ground_truth_is_the_nearest_pair_of_moving_piece_and_part() {
    let c = cell();
    let t = truth(&c.open);
    let ready = q([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]);
    let robot = c.hulls.posed(&c.panda.forward_kinematics(&ready));
    let clear = t.clearance(&robot).unwrap();
    assert!(clear.distance > 0.05, "{clear:?}");
    // With the base, the nearest pair is the base 1 cm above its pedestal, at every pose.
    let base = c.panda.link("panda_link0").unwrap();
    let all = robot.clearance(t.obstacles(), |_, _| false).unwrap();
    assert_eq!(all.piece, Piece::Link(base));
    assert_eq!(all.obstacle, t.find("room", "pedestal").unwrap());
    assert!((all.distance - 0.01).abs() < 1e-3, "{all:?}");
    // Reaching down into the open door: the hand meets the door's panel, with a depth.
    let into = q([-0.8, 0.9, 0.0, -1.2, 0.0, 2.1, 0.0]);
    let robot = c.hulls.posed(&c.panda.forward_kinematics(&into));
    let hit = t.clearance(&robot).unwrap();
    assert!(hit.distance < 0.0, "{hit:?}");
    // The pruned search over all parts is the least of the parts one at a time.
    let least = (0..t.obstacles().len())
        .filter_map(|k| {
            robot.clearance(t.obstacles(), |piece, j| {
                j != k || piece == Piece::Link(base)
            })
        })
        .map(|one| one.distance)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(least, hit.distance);
    // A posed scene of another scene is refused.
    let one_part = Scene::from_spec(scene::SceneSpec {
        version: scene::FORMAT_VERSION,
        bodies: vec![c.scene.spec().bodies[0].clone()],
    })
    .unwrap();
    assert!(matches!(
        SceneTruth::new(&one_part, &c.open, &[base]),
        Err(WorkcellError::Mismatch(_))
    ));
    // An unknown part is an error.
    assert!(matches!(
        t.find("room", "roof"),
        Err(WorkcellError::UnknownPart(_))
    ));
}

#[test]
fn ground_truth_agrees_with_the_scene_field_on_a_ball() {
    // A ball held in the hand, far from the robot's links: its clearance is the scene's
    // signed distance at its centre minus its radius (both exact).
    let c = cell();
    let mut hulls = c.hulls.clone();
    let hand = c.panda.link("panda_hand").unwrap();
    let link_from_ball = nalgebra::Isometry3::translation(0.0, 0.0, 0.30);
    hulls
        .hold(kinematics_panda::Held {
            name: "ball".into(),
            link: hand,
            link_from_object: link_from_ball,
            shape: SharedShape::ball(0.03),
        })
        .unwrap();
    let t = truth(&c.open);
    for values in [
        [-0.8, 0.2, 0.0, -1.9, 0.0, 2.1, 0.0],
        [-0.6, 0.5, 0.2, -1.7, 0.1, 2.2, 0.3],
    ] {
        let poses = c.panda.forward_kinematics(&q(values));
        let robot = hulls.posed(&poses);
        let centre = poses.get(hand) * link_from_ball * Point3::origin();
        let ball = robot
            .clearance(t.obstacles(), |piece, _| piece != Piece::Held(0))
            .unwrap();
        let field = c.open.distance(&centre.coords) - 0.03;
        assert!((ball.distance - field).abs() < 1e-6, "{ball:?} vs {field}");
    }
}

fn small_camera(panda: &Panda) -> WristCamera {
    WristCamera {
        camera: DepthCamera {
            intrinsics: Intrinsics::d435().decimated(4).unwrap(),
            noise: None,
            ..DepthCamera::d435(0)
        },
        ..WristCamera::d435(panda, 0).unwrap()
    }
}

#[test]
fn the_wrist_camera_sees_the_scene_and_its_own_fingers_on_their_surfaces() {
    let c = cell();
    let poses = c.panda.forward_kinematics(&over_the_door());
    let robot = c.hulls.posed(&poses);
    let camera = small_camera(&c.panda);
    // The camera sits outside every piece of the robot.
    let origin = camera.world_from_camera(&poses) * Point3::origin();
    assert!(robot.point_distance(&origin).0 > 0.005);
    let image = camera.render(&poses, &c.open, &robot, 0).unwrap();
    let world = camera.world_from_camera(&poses);
    let points = image.points(&world);
    let (mut on_scene, mut on_robot) = (0, 0);
    for (p, seen) in &points {
        if *seen == SEEN_SCENE {
            on_scene += 1;
            assert!(c.open.distance(&p.coords).abs() < 1e-9, "{p}");
        } else {
            assert_eq!(*seen, SEEN_ROBOT);
            on_robot += 1;
            assert!(robot.point_distance(p).0.abs() < 1e-9, "{p}");
        }
    }
    assert!(on_scene > 5_000, "{on_scene} scene points");
    assert!(on_robot > 50, "{on_robot} robot points");
}

#[test]
fn the_filter_removes_the_robot_beyond_its_margin() {
    let c = cell();
    let poses = c.panda.forward_kinematics(&over_the_door());
    let robot = c.hulls.posed(&poses);
    let camera = small_camera(&c.panda);
    let image = camera.render(&poses, &c.open, &robot, 0).unwrap();
    let points = image.points(&camera.world_from_camera(&poses));
    let mut leaks = Vec::new();
    for margin in [0.0, 0.015] {
        let filter = RobotFilter::new(rdf(), &c.panda, &poses, &robot, margin).unwrap();
        let mut map = CloudMap::new(VOXEL).unwrap();
        let counts = merge_frame(&mut map, &points, &filter, &robot);
        assert_eq!(counts.points, points.len());
        assert_eq!(counts.merge.new_cells, map.len());
        // No kept point is within the margin of the robot by the exact distance.
        if margin > 0.0 {
            assert_eq!(counts.within_margin, 0, "{counts:?}");
            assert_eq!(counts.robot_kept, 0, "{counts:?}");
            for p in map.points() {
                assert!(robot.point_distance(&p).0 >= margin);
            }
        }
        leaks.push(counts.robot_kept);
        // The box shortcut keeps only points far from the robot by the exact distance, and
        // removes no more than the field alone.
        for (p, _) in &points {
            if filter.keep(p) && !filter.learned_keep(p) {
                assert!(robot.point_distance(p).0 > margin + crate::BOX_SLACK);
            }
            if !filter.keep(p) {
                assert!(!filter.learned_keep(p));
            }
        }
    }
    println!("robot points kept at margins 0 and 1.5 cm: {leaks:?}");
    assert!(RobotFilter::new(rdf(), &c.panda, &poses, &robot, -0.01).is_err());
    assert!(RobotFilter::new(rdf(), &c.panda, &poses, &robot, f64::NAN).is_err());
}

#[test]
fn the_kitchen_sweep_looks_at_the_dishwasher_from_reachable_poses() {
    let c = cell();
    let camera = WristCamera::d435(&c.panda, 0).unwrap();
    let sweep = crate::Sweep::kitchen(3);
    let views = sweep.views(&c.panda, &camera, 8);
    assert!(views.len() >= 6, "{} of 8 views reached", views.len());
    for v in &views {
        // The camera is where the forward kinematics put it, and looks at the target to
        // within the jitter of the aim.
        let fk = camera.world_from_camera(&c.panda.forward_kinematics(&v.q));
        assert!((fk.translation.vector - v.world_from_camera.translation.vector).norm() < 1e-12);
        let look = v.world_from_camera.rotation * nalgebra::Vector3::z();
        let to_target = (sweep.target - v.world_from_camera.translation.vector).normalize();
        assert!(look.angle(&to_target) < 0.2, "{}", look.angle(&to_target));
        let robot = c.hulls.posed(&c.panda.forward_kinematics(&v.q));
        assert!(truth(&c.open).clearance(&robot).unwrap().distance > 0.0);
    }
    // The same seed gives the same views.
    assert_eq!(views, sweep.views(&c.panda, &camera, 8));
}

#[test]
fn the_self_view_gives_the_same_frames_as_casting_every_piece() {
    let c = cell();
    let camera = WristCamera {
        camera: DepthCamera {
            intrinsics: Intrinsics::d435().decimated(4).unwrap(),
            ..DepthCamera::d435(4)
        },
        ..WristCamera::d435(&c.panda, 4).unwrap()
    };
    let view = camera.self_view(&c.panda, &c.hulls).unwrap();
    // The last link, the hand and both fingers; some of the image sees them.
    assert_eq!(view.rigid().len(), 4, "{:?}", view.rigid());
    assert!(view.covered() > 100, "{}", view.covered());
    for values in [
        [-0.8, 0.2, 0.0, -1.9, 0.0, 2.1, 0.0],
        [-0.6, 0.5, 0.2, -1.7, 0.1, 2.2, 0.3],
    ] {
        let poses = c.panda.forward_kinematics(&q(values));
        let robot = c.hulls.posed(&poses);
        let every = camera.render(&poses, &c.open, &robot, 7).unwrap();
        let fast = camera
            .render_with_self(&c.panda, &poses, &c.open, &robot, &view, 7)
            .unwrap();
        assert_eq!(every.seen, fast.seen);
        for (a, b) in every.depth.iter().zip(&fast.depth) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
    }
    // A fixed image of another camera is refused.
    let poses = c.panda.forward_kinematics(&over_the_door());
    let robot = c.hulls.posed(&poses);
    let full = WristCamera::d435(&c.panda, 4).unwrap();
    assert!(
        full.render_with_self(&c.panda, &poses, &c.open, &robot, &view, 0)
            .is_err()
    );
    let mut other = c.panda.clone();
    other.set_finger_opening(0.01).unwrap();
    let poses = other.forward_kinematics(&over_the_door());
    let robot = c.hulls.posed(&poses);
    assert!(
        camera
            .render_with_self(&other, &poses, &c.open, &robot, &view, 0)
            .is_err()
    );
}

#[test]
fn rasterised_hulls_are_what_rays_cast_at_the_hulls_see() {
    use crate::RobotTarget;
    use nalgebra::{Isometry3, Vector3};
    use scene::RayTarget;
    let c = cell();
    let camera = small_camera(&c.panda);
    let ready = q([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]);
    let up = Vector3::new(0.0, 0.0, -1.0);
    let mut views = Vec::new();
    for config in [
        over_the_door(),
        ready,
        q([-0.6, 0.5, 0.2, -1.7, 0.1, 2.2, 0.3]),
    ] {
        // The wrist camera (link 7 reaches behind its plane, so its faces are clipped) and a
        // camera outside the robot that sees the whole arm.
        let poses = c.panda.forward_kinematics(&config);
        views.push((config, camera.world_from_camera(&poses)));
        let eye = Point3::new(1.1, 0.4, 0.7);
        views.push((
            config,
            Isometry3::face_towards(&eye, &Point3::new(0.2, 0.0, 0.4), &up),
        ));
    }
    let mut robot_pixels = 0;
    for (config, pose) in views {
        let robot = c.hulls.posed(&c.panda.forward_kinematics(&config));
        let (raster, rays) = camera.robot_layers(&pose, &robot, |_| true).unwrap();
        assert_eq!(rays.pieces(), 0, "every hull is rasterised");
        let fast = camera
            .camera
            .render_with(&pose, &[], &[&raster], 0)
            .unwrap();
        let all = RobotTarget::new(&robot, |_| true);
        let cast = camera
            .camera
            .render(&pose, &[&all as &dyn RayTarget], 0)
            .unwrap();
        let mut differ = 0;
        for (k, (a, b)) in fast.depth.iter().zip(&cast.depth).enumerate() {
            if *a > 0.0 && *b > 0.0 {
                assert!((a - b).abs() < 1e-9, "pixel {k}: {a} vs {b}");
                robot_pixels += 1;
            } else if (*a > 0.0) != (*b > 0.0) {
                differ += 1;
            }
        }
        // Only a pixel whose ray grazes a hull's edge may be seen by one and not the other.
        println!("{differ} pixels differ");
        assert!(differ <= 3, "{differ} pixels differ");
    }
    println!("{robot_pixels} robot pixels compared");
    assert!(robot_pixels > 5_000, "{robot_pixels} robot pixels compared");
    // A camera inside a hull cannot rasterise it; cast as a ray, it sees nothing valid.
    let poses = c.panda.forward_kinematics(&over_the_door());
    let robot = c.hulls.posed(&poses);
    let inside = Isometry3::translation(0.0, 0.0, 0.1);
    let (_, rays) = camera.robot_layers(&inside, &robot, |_| true).unwrap();
    assert_eq!(rays.pieces(), 1);
    let image = camera
        .camera
        .render_with(&inside, &[&rays], &[], 0)
        .unwrap();
    assert_eq!(image.valid(), 0);
}
