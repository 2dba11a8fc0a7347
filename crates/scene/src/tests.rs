//! The scene format's validation, the posed distance against an independent computation and
//! finite differences, and the kitchen's joints.

use fields::{DistanceField, DistanceFieldHessian, fd};
use nalgebra::{Point3, Vector3};
use proptest::prelude::*;

use crate::kitchen::{self, kitchen};
use crate::{JointSpec, Scene, SceneError, SceneState, ShapeSpec};

fn scene() -> Scene {
    Scene::from_spec(kitchen()).unwrap()
}

#[test]
fn the_kitchen_is_stored_parents_first() {
    let s = scene();
    for (i, b) in s.bodies().iter().enumerate() {
        assert!(b.parent.is_none_or(|p| p < i), "{}", b.name);
    }
    let parts: usize = s.bodies().iter().map(|b| b.parts.len()).sum();
    assert!(parts > 100, "{parts} parts (the racks' wires and tines)");
    assert_eq!(s.spec(), &kitchen());
}

#[test]
fn malformed_descriptions_are_named_errors() {
    let with = |edit: &dyn Fn(&mut crate::SceneSpec)| {
        let mut spec = kitchen();
        edit(&mut spec);
        Scene::from_spec(spec).unwrap_err()
    };
    // A negative size.
    let e = with(&|s| {
        s.bodies[1].parts[2].shape = ShapeSpec::Box {
            half_extents: [0.1, -0.1, 0.1],
        }
    });
    assert!(
        e.to_string().contains("dishwasher/back.shape") && e.to_string().contains("positive"),
        "{e}"
    );
    // Two bodies of one name, two parts of one name.
    let e = with(&|s| s.bodies[2].name = "dishwasher".into());
    assert_eq!(
        e,
        SceneError::DuplicateName {
            name: "dishwasher".into(),
            within: String::new()
        }
    );
    let e = with(&|s| s.bodies[1].parts[1].name = "left".into());
    assert!(
        e.to_string()
            .contains("`left` is used twice in body `dishwasher`"),
        "{e}"
    );
    // A parent that does not exist, and a cycle.
    let e = with(&|s| s.bodies[5].parent = Some("sink".into()));
    assert!(
        e.to_string().contains("plates") && e.to_string().contains("sink"),
        "{e}"
    );
    let e = with(&|s| s.bodies[1].parent = Some("lower-rack".into()));
    assert!(e.to_string().contains("cycle"), "{e}");
    // Another version, a zero axis, a default outside the limits, a nameless body.
    let e = with(&|s| s.version = 2);
    assert_eq!(
        e,
        SceneError::Version {
            found: 2,
            supported: 1
        }
    );
    let e = with(&|s| {
        s.bodies[2].joint = JointSpec::Hinge {
            axis: [0.0; 3],
            min: 0.0,
            max: 1.0,
            default: 0.0,
        }
    });
    assert!(
        e.to_string().contains("door.joint") && e.to_string().contains("axis"),
        "{e}"
    );
    let e = with(&|s| {
        s.bodies[3].joint = JointSpec::Slide {
            axis: [1.0, 0.0, 0.0],
            min: 0.0,
            max: 0.3,
            default: 1.0,
        }
    });
    assert!(
        e.to_string().contains("lower-rack.joint") && e.to_string().contains("outside"),
        "{e}"
    );
    let e = with(&|s| s.bodies[0].name.clear());
    assert!(e.to_string().contains("needs a name"), "{e}");
    // A non-finite pose (JSON cannot hold one, a program can).
    let e = with(&|s| s.bodies[6].pose.rpy[2] = f64::NAN);
    assert!(
        e.to_string().contains("counter.pose") && e.to_string().contains("finite"),
        "{e}"
    );
}

#[test]
fn states_name_real_joints_within_their_limits() {
    let s = scene();
    for (body, value, needle) in [
        ("oven", 0.1, "no such body"),
        ("counter", 0.1, "fixed"),
        ("door", -0.1, "outside"),
        ("upper-rack", kitchen::RACK_TRAVEL + 0.01, "outside"),
        ("door", f64::NAN, "outside"),
    ] {
        let e = s
            .posed(&SceneState::from([(body.to_string(), value)]))
            .unwrap_err();
        assert!(
            e.to_string().contains(body) && e.to_string().contains(needle),
            "{e}"
        );
    }
}

/// An independent computation of the posed distance: every part's world pose composed by
/// hand from the description, the point brought into it, the solid queried, the minimum.
fn brute(s: &Scene, state: &SceneState, p: &Vector3<f64>) -> f64 {
    let poses = s.body_poses(state).unwrap();
    s.bodies()
        .iter()
        .zip(&poses)
        .flat_map(|(b, pose)| {
            b.parts
                .iter()
                .map(move |part| (pose * part.pose, part.solid))
        })
        .map(|(iso, solid)| solid.distance(&iso.inverse_transform_point(&Point3::from(*p)).coords))
        .fold(f64::INFINITY, f64::min)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn the_posed_distance_is_the_nearest_part_with_its_derivatives(
        x in -0.2..1.4f64, y in -1.0..1.0f64, z in -0.5..0.6f64,
        door in 0.0..kitchen::DOOR_MAX, rack in 0.0..kitchen::RACK_TRAVEL,
    ) {
        let s = scene();
        let state = SceneState::from([("door".to_string(), door), ("lower-rack".to_string(), rack)]);
        let posed = s.posed(&state).unwrap();
        let p = Vector3::new(x, y, z);
        let (d, g, h) = posed.distance_gradient_hessian(&p);
        prop_assert_eq!(d, brute(&s, &state, &p));
        prop_assert!((g.norm() - 1.0).abs() < 1e-9);
        // Finite differences where the nearest part does not change within the step.
        let e = 1e-6;
        let same = (0..3).all(|k| {
            let mut dp = Vector3::zeros();
            dp[k] = e;
            posed.nearest(&(p + dp), None).map(|n| n.0) == posed.nearest(&p, None).map(|n| n.0)
                && posed.nearest(&(p - dp), None).map(|n| n.0) == posed.nearest(&p, None).map(|n| n.0)
        });
        if same && d > 1e-3 {
            let g_fd = fd::gradient(|q| posed.distance(q), &p, e);
            prop_assert!((g - g_fd).norm() < 1e-5, "{} vs {}", g, g_fd);
            prop_assert!((h - h.transpose()).norm() < 1e-9);
        }
    }
}

#[test]
fn the_door_turns_towards_the_robot_and_the_racks_slide_out() {
    let s = scene();
    let door = s.bodies().iter().position(|b| b.name == "door").unwrap();
    let plates = s.bodies().iter().position(|b| b.name == "plates").unwrap();
    // The door's top edge: above its hinge when closed, towards −x and down when open.
    let top = |angle: f64| {
        let poses = s
            .body_poses(&SceneState::from([("door".to_string(), angle)]))
            .unwrap();
        poses[door] * Point3::new(0.0, 0.0, kitchen::DOOR[0])
    };
    let (closed, open) = (top(0.0), top(kitchen::DOOR_MAX));
    let reach = kitchen::DOOR[0];
    assert!((closed.x - (kitchen::FRONT_X - kitchen::DOOR[1] / 2.0)).abs() < 1e-12);
    assert!((closed.x - open.x - reach * kitchen::DOOR_MAX.sin()).abs() < 1e-12);
    assert!((closed.z - open.z - reach * (1.0 - kitchen::DOOR_MAX.cos())).abs() < 1e-12);
    // Wide open it stays clear of the pedestal and the floor: every point of a 1 cm grid over
    // the panel's outer and inner faces keeps 5 cm from the pedestal and 2 cm from the floor
    // (its bottom edge turns about the hinge, 5 cm above the floor).
    let posed = s
        .posed(&SceneState::from([("door".to_string(), kitchen::DOOR_MAX)]))
        .unwrap();
    let room = s.bodies().iter().position(|b| b.name == "room").unwrap();
    let panel = posed.parts().iter().find(|p| p.body == door).unwrap();
    let (half_w, half_h) = (kitchen::DISHWASHER[0] / 2.0, kitchen::DOOR[0] / 2.0);
    let room_parts: Vec<_> = posed.parts().iter().filter(|p| p.body == room).collect();
    let (floor, pedestal) = (room_parts[0], room_parts[1]);
    let (mut to_floor, mut to_pedestal) = (f64::INFINITY, f64::INFINITY);
    for side in [-1.0, 1.0] {
        for i in 0..=60 {
            for k in 0..=70 {
                let local = Point3::new(
                    side * kitchen::DOOR[1] / 2.0,
                    -half_w + i as f64 * 0.01,
                    -half_h + k as f64 * 0.01,
                );
                let w = panel.world_from_part * local;
                to_floor = to_floor.min(floor.distance_gradient_hessian(&w.coords).0);
                to_pedestal = to_pedestal.min(pedestal.distance_gradient_hessian(&w.coords).0);
            }
        }
    }
    assert!(
        to_pedestal > 0.05,
        "the open door comes within {to_pedestal} m of the pedestal"
    );
    assert!(
        to_floor > 0.02,
        "the open door comes within {to_floor} m of the floor"
    );
    // The plates ride on the lower rack.
    let plate = |rack: f64| {
        s.body_poses(&SceneState::from([("lower-rack".to_string(), rack)]))
            .unwrap()[plates]
            .translation
            .vector
    };
    assert!((plate(0.0) - plate(0.2) - Vector3::new(0.2, 0.0, 0.0)).norm() < 1e-12);
    // The plates stand upright (their axis along x) and clear the rack's wires.
    let ShapeSpec::Cylinder { radius, .. } = kitchen().bodies[5].parts[0].shape else {
        panic!("plates are cylinders")
    };
    assert_eq!(radius, kitchen::PLATE[0]);
    assert!(
        matches!(kitchen().bodies[2].joint, JointSpec::Hinge { max, .. } if max == kitchen::DOOR_MAX)
    );
}

#[test]
fn rays_hit_each_primitive_where_the_geometry_says() {
    use crate::Solid;
    use fields::{Capsule, Cuboid, Cylinder, Sphere};
    let x = Vector3::x();
    // (solid, origin, direction, expected hit).
    type Case = (Solid, Vector3<f64>, Vector3<f64>, Option<f64>);
    let cases: [Case; 7] = [
        // A box face 0.3 from the origin's side, from 1 m away.
        (
            Solid::Box(Cuboid::new(Vector3::new(0.3, 0.2, 0.1)).unwrap()),
            Vector3::new(-1.3, 0.0, 0.0),
            x,
            Some(1.0),
        ),
        // A sphere along a chord: t = 2 − √(0.25 − 0.09) = 1.6.
        (
            Solid::Sphere(Sphere::new(0.5).unwrap()),
            Vector3::new(-2.0, 0.3, 0.0),
            x,
            Some(1.6),
        ),
        // The cylinder (along z) from the side and from above its top.
        (
            Solid::Cylinder(Cylinder::new(0.1, 0.02).unwrap()),
            Vector3::new(-1.0, 0.0, 0.01),
            x,
            Some(0.9),
        ),
        (
            Solid::Cylinder(Cylinder::new(0.1, 0.02).unwrap()),
            Vector3::new(0.05, 0.0, 1.0),
            -Vector3::z(),
            Some(0.98),
        ),
        // The capsule's round end along its axis: t = 1 − (0.2 + 0.05).
        (
            Solid::Capsule(Capsule::new(0.05, 0.2).unwrap()),
            Vector3::new(0.0, 0.0, 1.0),
            -Vector3::z(),
            Some(0.75),
        ),
        // Past the capsule's side, and from inside the box.
        (
            Solid::Capsule(Capsule::new(0.05, 0.2).unwrap()),
            Vector3::new(-1.0, 0.06, 0.0),
            x,
            None,
        ),
        (
            Solid::Box(Cuboid::new(Vector3::new(0.3, 0.2, 0.1)).unwrap()),
            Vector3::zeros(),
            x,
            Some(0.0),
        ),
    ];
    for (i, (solid, o, d, expect)) in cases.into_iter().enumerate() {
        let t = solid.cast_ray(&o, &d, 10.0);
        match (t, expect) {
            (Some(t), Some(e)) => assert!((t - e).abs() < 1e-12, "case {i}: {t} vs {e}"),
            (t, e) => assert_eq!(t.is_some(), e.is_some(), "case {i}: {t:?} vs {e:?}"),
        }
        // The hit point lies on the surface (the distance is 0 there).
        if let Some(t) = t.filter(|t| *t > 0.0) {
            assert!(solid.distance(&(o + t * d)).abs() < 1e-12, "case {i}");
        }
    }
}

/// Grazing rays on small round solids from afar: the hit's normal is a unit vector however
/// little of the surface the ray meets (`(p − c) / r` alone is off by the hit's error over `r`).
#[test]
fn grazing_hits_on_small_round_solids_have_unit_normals() {
    use crate::Solid;
    use fields::{Capsule, Cylinder, Sphere};
    let r = 0.01;
    let solids = [
        Solid::Sphere(Sphere::new(r).unwrap()),
        Solid::Capsule(Capsule::new(r, 0.025).unwrap()),
        Solid::Cylinder(Cylinder::new(r, 0.025).unwrap()),
    ];
    let x = Vector3::x();
    let (mut worst, mut hits) = (0.0f64, 0);
    for solid in &solids {
        // Rays along x from 1.2 m that pass the surface's farthest point across the ray by a
        // share 10⁻ᵏ of the radius, k = 4 … 15: beside the axis (the sphere, the walls) and
        // over the capsule's end cap.
        for k in 4..=15 {
            let inside = r * (1.0 - 10f64.powi(-k));
            for o in [
                Vector3::new(-1.2, inside, 0.0),
                Vector3::new(-1.2, 0.0, 0.025 + inside),
            ] {
                if let Some((t, n)) = solid.cast_ray_and_normal(&o, &x, 3.0) {
                    assert!(t > 1.0, "{t}");
                    worst = worst.max((n.norm() - 1.0).abs());
                    hits += 1;
                }
            }
        }
    }
    // Every ray hits beside the axis; over the end only the capsule is there.
    assert_eq!(hits, 12 * 4);
    assert!(worst < 1e-14, "a normal's norm is off by {worst:e}");
}

#[test]
fn a_ray_into_the_dishwasher_meets_the_door_or_what_lies_behind_it() {
    let s = scene();
    let y = kitchen::DISHWASHER_Y + 0.2;
    // Between the racks: above the lower rack's plates, below the upper rack.
    let origin = Vector3::new(0.0, y, kitchen::FLOOR_Z + 0.30);
    let dir = nalgebra::Unit::new_normalize(Vector3::x());
    let closed = s.posed(&SceneState::new()).unwrap();
    let (t, k) = closed.cast_ray(&origin, &dir, 3.0).unwrap();
    // The closed door's outer face.
    assert!(
        (t - (kitchen::FRONT_X - kitchen::DOOR[1])).abs() < 1e-12,
        "{t}"
    );
    assert_eq!(s.bodies()[closed.parts()[k].body].name, "door");
    // Open, the ray passes over the door and goes in, to the tub's back wall (the racks at
    // this height are below it).
    let open = s
        .posed(&SceneState::from([("door".to_string(), kitchen::DOOR_MAX)]))
        .unwrap();
    let (t_open, k_open) = open.cast_ray(&origin, &dir, 3.0).unwrap();
    assert!(t_open > t + 0.3, "{t_open}");
    let hit = origin + t_open * dir.into_inner();
    assert!(open.distance(&hit).abs() < 1e-12);
    assert_ne!(s.bodies()[open.parts()[k_open].body].name, "door");
    // Nothing in the other direction within 1 m.
    assert!(closed.cast_ray(&origin, &-dir, 1.0).is_none());
}

#[test]
fn stacked_cups_are_a_seeded_placeable_obstacle() {
    let a = kitchen::seeded_positions(7, 40, [0.3, 0.6], [-0.2, 0.2], 0.0);
    assert_eq!(
        a,
        kitchen::seeded_positions(7, 40, [0.3, 0.6], [-0.2, 0.2], 0.0)
    );
    assert_ne!(
        a,
        kitchen::seeded_positions(8, 40, [0.3, 0.6], [-0.2, 0.2], 0.0)
    );
    assert!(
        a.iter()
            .all(|p| (0.3..=0.6).contains(&p[0]) && (-0.2..=0.2).contains(&p[1]))
    );
    let mut spec = kitchen();
    spec.bodies.push(kitchen::stacked_cups("stack", a[0], 3));
    let s = Scene::from_spec(spec).unwrap();
    let posed = s.posed(&SceneState::new()).unwrap();
    // The stack's top is its base plus two steps and a cup's height.
    let top = a[0][2] + 2.0 * kitchen::CUP_STACK_STEP + 2.0 * kitchen::CUP[1];
    let above = Vector3::new(a[0][0], a[0][1], top + 0.1);
    let stack = s.bodies().iter().position(|b| b.name == "stack").unwrap();
    assert!((posed.body_distance(stack, &above).0 - 0.1).abs() < 1e-12);
    // Two stacks of one name are refused like any other duplicate.
    let mut twice = kitchen();
    twice.bodies.push(kitchen::stacked_cups("stack", a[0], 2));
    twice.bodies.push(kitchen::stacked_cups("stack", a[1], 2));
    assert!(matches!(
        Scene::from_spec(twice),
        Err(SceneError::DuplicateName { .. })
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn the_hierarchy_finds_the_same_first_hit_as_every_part_in_turn(
        x in -0.2..1.2f64, y in -1.0..0.8f64, z in -0.05..0.8f64,
        theta in 0.0..std::f64::consts::PI, phi in 0.0..std::f64::consts::TAU,
        door in 0.0..kitchen::DOOR_MAX, rack in 0.0..kitchen::RACK_TRAVEL,
    ) {
        let s = scene();
        let state = SceneState::from([("door".to_string(), door), ("lower-rack".to_string(), rack)]);
        let posed = s.posed(&state).unwrap();
        let o = Vector3::new(x, y, z);
        let d = nalgebra::Unit::new_normalize(Vector3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        ));
        let (fast, each) = (posed.cast_ray(&o, &d, 3.0), posed.cast_ray_each(&o, &d, 3.0));
        prop_assert_eq!(fast.is_some(), each.is_some());
        if let (Some(a), Some(b)) = (fast, each) {
            prop_assert!((a.0 - b.0).abs() < 1e-12, "{a:?} vs {b:?}");
        }
    }
}

/// parry's ray cast against the solid (an independent computation: GJK for the cylinder).
fn parry_cast(solid: &crate::Solid, o: &Vector3<f64>, d: &Vector3<f64>, max: f64) -> Option<f64> {
    use crate::Solid;
    use parry3d_f64::math::Vector as V;
    use parry3d_f64::query::{Ray, RayCast};
    use parry3d_f64::shape;
    let ray =
        |o: &Vector3<f64>, d: &Vector3<f64>| Ray::new(V::new(o.x, o.y, o.z), V::new(d.x, d.y, d.z));
    match solid {
        Solid::Box(b) => {
            let h = b.half_extents();
            shape::Cuboid::new(V::new(h.x, h.y, h.z)).cast_local_ray(&ray(o, d), max, true)
        }
        Solid::Sphere(s) => shape::Ball::new(s.radius()).cast_local_ray(&ray(o, d), max, true),
        Solid::Capsule(c) => {
            shape::Capsule::new_z(c.half_length(), c.radius()).cast_local_ray(&ray(o, d), max, true)
        }
        // parry's cylinder stands along y: turn ours (z) onto it.
        Solid::Cylinder(c) => {
            let turn = |v: &Vector3<f64>| Vector3::new(v.x, v.z, -v.y);
            shape::Cylinder::new(c.half_height(), c.radius()).cast_local_ray(
                &ray(&turn(o), &turn(d)),
                max,
                true,
            )
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    /// The closed-form ray casts agree with parry's (GJK for the cylinder) on random solids
    /// and rays, and each hit lies on the surface with the outward normal there.
    #[test]
    fn closed_form_ray_casts_agree_with_parry(
        kind in 0..4usize,
        a in 0.01..0.5f64, b in 0.01..0.5f64, c in 0.01..0.5f64,
        o in prop::array::uniform3(-1.0..1.0f64),
        theta in 0.0..std::f64::consts::PI, phi in 0.0..std::f64::consts::TAU,
    ) {
        use crate::Solid;
        use fields::{Capsule, Cuboid, Cylinder, Sphere};
        let solid = match kind {
            0 => Solid::Box(Cuboid::new(Vector3::new(a, b, c)).unwrap()),
            1 => Solid::Sphere(Sphere::new(a).unwrap()),
            2 => Solid::Cylinder(Cylinder::new(a, b).unwrap()),
            _ => Solid::Capsule(Capsule::new(a, b).unwrap()),
        };
        let o = Vector3::from(o);
        let d = Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
        let ours = solid.cast_ray_and_normal(&o, &d, 3.0);
        let theirs = parry_cast(&solid, &o, &d, 3.0);
        match (ours, theirs) {
            (Some((t, n)), Some(t_p)) => {
                prop_assert!((t - t_p).abs() < 1e-7, "{t} vs parry's {t_p}");
                if t > 0.0 {
                    let at = o + d * t;
                    prop_assert!(solid.distance(&at).abs() < 1e-12);
                    prop_assert!((n.norm() - 1.0).abs() < 1e-12);
                    // The normal faces the ray, and points out: a step along it leaves.
                    prop_assert!(n.dot(&d) <= 1e-12);
                    prop_assert!(solid.distance(&(at + n * 1e-6)) > 0.0);
                } else {
                    prop_assert!(solid.distance(&o) <= 1e-12);
                }
            }
            (None, None) => {}
            // One sees a graze the other does not: the ray then passes within a hair.
            (Some((t, _)), None) => prop_assert!(solid.distance(&(o + d * t)).abs() < 1e-9),
            (None, Some(t_p)) => prop_assert!(solid.distance(&(o + d * t_p)) < 1e-6, "parry {t_p}"),
        }
    }
}

#[test]
fn a_solids_bounding_radius_is_its_farthest_point_from_its_origin() {
    use crate::Solid;
    let shapes = [
        (
            ShapeSpec::Box {
                half_extents: [0.1, 0.2, 0.3],
            },
            0.14f64.sqrt(),
        ),
        (
            ShapeSpec::Cylinder {
                radius: 0.11,
                half_height: 0.005,
            },
            0.11f64.hypot(0.005),
        ),
        (
            ShapeSpec::Capsule {
                radius: 0.02,
                half_length: 0.1,
            },
            0.12,
        ),
        (ShapeSpec::Sphere { radius: 0.04 }, 0.04),
    ];
    for (spec, want) in shapes {
        let solid = Solid::from_spec("s", &spec).unwrap();
        assert!((solid.bounding_radius() - want).abs() < 1e-15, "{spec:?}");
        // Independently: the farthest of many directions' support points, from parry.
        let (local, shape) = solid.parry_shape();
        let mut far: f64 = 0.0;
        for i in 0..400 {
            let (theta, phi) = (
                std::f64::consts::PI * (i as f64 + 0.5) / 400.0,
                2.4 * i as f64,
            );
            let dir = Vector3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            );
            let d = local.inverse_transform_vector(&dir);
            let p = parry3d_f64::shape::SupportMap::local_support_point(
                shape.as_support_map().unwrap(),
                parry3d_f64::math::Vector::new(d.x, d.y, d.z),
            );
            far = far.max(Vector3::new(p.x, p.y, p.z).norm());
        }
        assert!(
            far <= want + 1e-12 && far > want - 0.02 * want,
            "{spec:?}: {far} vs {want}"
        );
    }
}

#[test]
fn surface_samples_lie_on_the_union_and_follow_the_area() {
    let s = scene();
    let posed = s.posed(&SceneState::new()).unwrap();
    let samples = posed.surface_samples(0.05, 4);
    let area: f64 = posed.parts().iter().map(|p| p.solid.surface_area()).sum();
    // At most one per spacing² of area (rounded up per part), fewer where parts overlap.
    assert!(samples.len() as f64 <= area / 25e-4 + posed.parts().len() as f64);
    assert!(
        samples.len() as f64 > 0.5 * area / 25e-4,
        "{} of {area} m²",
        samples.len()
    );
    for p in &samples {
        let d = posed.distance(&p.coords);
        assert!(d.abs() < 1e-9, "{d}");
    }
    // Same seed, same points; a bad spacing gives none.
    assert_eq!(posed.surface_samples(0.05, 4), samples);
    assert!(posed.surface_samples(0.0, 4).is_empty());
    // The areas against their closed forms for a unit box and ball.
    use crate::Solid;
    let cube = Solid::from_spec(
        "c",
        &ShapeSpec::Box {
            half_extents: [0.5; 3],
        },
    )
    .unwrap();
    assert!((cube.surface_area() - 6.0).abs() < 1e-12);
    let ball = Solid::from_spec("b", &ShapeSpec::Sphere { radius: 1.0 }).unwrap();
    assert!((ball.surface_area() - 4.0 * std::f64::consts::PI).abs() < 1e-12);
}
