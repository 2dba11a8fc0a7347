//! The held object's term: the smaller of the bare field and `d / L`, the term's derivatives
//! against finite differences, its sign, and the lever bound against an independent
//! finite-difference Jacobian's largest singular value.

use std::sync::Arc;

use fields::{Matrix, Vector};
use kinematics_panda::{ARM_JOINTS, Attached, Pose};
use nalgebra::{Point3, Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};

use crate::error::CdfError;
use crate::tests::{ready, robot, small_data};
use crate::{Cdf, CdfJet, HeldByLever, NO_TOUCH, PointConfigField, lever_bound};

type Q = Vector<ARM_JOINTS>;

/// A plate held as PLACE PLATE holds it: 11 cm radius, 1 cm thick, 10 cm beyond the TCP.
fn plate() -> (Attached, fields::Cylinder) {
    let panda = &robot().panda;
    let disc = fields::Cylinder::new(0.11, 0.005).unwrap();
    (
        Attached {
            name: "plate".into(),
            link: panda.link("panda_hand_tcp").unwrap(),
            link_from_object: Pose::from_parts(
                Translation3::new(0.0, 0.0, 0.1),
                UnitQuaternion::from_euler_angles(-std::f64::consts::FRAC_PI_2, 0.0, 0.0),
            ),
            radius: 0.111,
            field: Arc::new(disc),
        },
        disc,
    )
}

/// Points on the plate's rim (object frame).
fn rim() -> Vec<Point3<f64>> {
    (0..12)
        .flat_map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 12.0;
            [-0.005, 0.005].map(|z| Point3::new(0.11 * a.cos(), 0.11 * a.sin(), z))
        })
        .collect()
}

fn near_ready(rng: &mut rand_chacha::ChaCha8Rng) -> Q {
    ready() + Q::from_fn(|_, _| rng.random_range(-0.3..0.3))
}

/// A signed field that knows nothing (every value [`NO_TOUCH`]).
struct Nothing;

impl PointConfigField for Nothing {
    fn is_signed(&self) -> bool {
        true
    }

    fn jet(&self, _p: &Point3<f64>, _q: &Q, _hessian: bool) -> Result<CdfJet, CdfError> {
        Ok(CdfJet::none())
    }
}

#[test]
fn the_held_field_is_the_smaller_of_the_bare_one_and_the_objects_distance_over_its_lever() {
    let panda = &robot().panda;
    let (object, disc) = plate();
    let bare = Cdf::new(small_data().clone()).unwrap();
    let lever = 1.3;
    let held = HeldByLever {
        bare: &bare,
        panda,
        object: &object,
        lever,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (mut from_object, mut from_bare) = (0, 0);
    for _ in 0..40 {
        let q = near_ready(&mut rng);
        let frame = panda.forward_kinematics(&q).get(object.link) * object.link_from_object;
        // A point beside the plate's face, off its rim.
        let r = rng.random_range(0.0..0.09);
        let a = rng.random_range(0.0..std::f64::consts::TAU);
        let z = rng.random_range(0.01..0.12) * if rng.random::<bool>() { 1.0 } else { -1.0 };
        let p = frame.transform_point(&Point3::new(r * a.cos(), r * a.sin(), z));
        let d = fields::DistanceField::distance(&disc, &frame.inverse_transform_point(&p).coords);
        assert!((d - (z.abs() - 0.005)).abs() < 1e-12);
        let jet = held.jet(&p, &q, true).unwrap();
        let b = bare.jet(&p, &q, true).unwrap();
        let expected = b.distance.min(d / lever);
        assert!(
            (jet.distance - expected).abs() < 1e-14,
            "{jet:?} vs {expected}"
        );
        if d / lever < b.distance {
            from_object += 1;
        } else {
            from_bare += 1;
        }
        // The object's term: its derivatives are those of its value.
        let o = held.object_jet(&p, &q).unwrap();
        let step = 1e-6;
        let mut g_fd = Q::zeros();
        let mut h_fd = Matrix::<ARM_JOINTS>::zeros();
        for j in 0..ARM_JOINTS {
            let (mut qp, mut qm) = (q, q);
            qp[j] += step;
            qm[j] -= step;
            let (op, om) = (
                held.object_jet(&p, &qp).unwrap(),
                held.object_jet(&p, &qm).unwrap(),
            );
            g_fd[j] = (op.distance - om.distance) / (2.0 * step);
            h_fd.set_column(j, &((op.grad - om.grad) / (2.0 * step)));
        }
        assert!((o.grad - g_fd).norm() < 1e-6, "{} vs {g_fd}", o.grad);
        assert!((o.hess - h_fd).norm() < 1e-5 * (1.0 + o.hess.norm()));
    }
    // Points of the bare field's small grid; a short lever makes the plate's term the larger
    // at some.
    let short = HeldByLever {
        lever: 0.02,
        ..held
    };
    for _ in 0..40 {
        let q = near_ready(&mut rng);
        let (r, z, a) = (
            rng.random_range(0.46..0.54),
            rng.random_range(0.36..0.44),
            rng.random_range(-0.3..0.3),
        );
        let p = Point3::new(r * f64::cos(a), r * f64::sin(a), z);
        let jet = short.jet(&p, &q, true).unwrap();
        let b = bare.jet(&p, &q, true).unwrap();
        let o = short.object_jet(&p, &q).unwrap();
        if b.distance <= o.distance {
            assert_eq!(jet, b);
            from_bare += 1;
        } else {
            assert_eq!(jet, o);
            from_object += 1;
        }
    }
    assert!(
        from_object > 0 && from_bare > 0,
        "{from_object} {from_bare}"
    );
    // Inside the plate: negative beside a signed field, the distance alone beside an
    // unsigned one (its caller signs it by the hulls).
    let q = ready();
    let frame = panda.forward_kinematics(&q).get(object.link) * object.link_from_object;
    let centre = frame.transform_point(&Point3::origin());
    let signed = HeldByLever {
        bare: &Nothing,
        panda,
        object: &object,
        lever,
    };
    let inside = signed.jet(&centre, &q, false).unwrap();
    assert!(
        (inside.distance + 0.005 / lever).abs() < 1e-12,
        "{inside:?}"
    );
    assert_eq!(inside.hess, Matrix::<ARM_JOINTS>::zeros());
    let unsigned = held.jet(&centre, &q, true).unwrap();
    assert!((unsigned.distance - 0.005 / lever).abs() < 1e-12);
    // A lever that is not a positive length leaves the bare field alone.
    for bad in [0.0, -1.0, f64::NAN] {
        let off = HeldByLever {
            lever: bad,
            ..signed
        };
        assert_eq!(off.jet(&centre, &q, false).unwrap().distance, NO_TOUCH);
    }
}

#[test]
fn the_lever_bound_is_the_largest_singular_value_of_the_points_jacobian() {
    let panda = &robot().panda;
    let (object, _) = plate();
    let points: Vec<Point3<f64>> = rim()
        .iter()
        .map(|p| object.link_from_object.transform_point(p))
        .collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    let configurations: Vec<Q> = (0..4).map(|_| near_ready(&mut rng)).collect();
    let bound = lever_bound(panda, object.link, &points, &configurations);
    // Independently: the Jacobian of each point by central differences of forward kinematics.
    let mut worst: f64 = 0.0;
    for q in &configurations {
        for p in &points {
            let at = |q: &Q| {
                panda
                    .forward_kinematics(q)
                    .get(object.link)
                    .transform_point(p)
                    .coords
            };
            let step = 1e-6;
            let j = nalgebra::Matrix3xX::from_fn(ARM_JOINTS, |r, c| {
                let (mut qp, mut qm) = (*q, *q);
                qp[c] += step;
                qm[c] -= step;
                (at(&qp)[r] - at(&qm)[r]) / (2.0 * step)
            });
            worst = worst.max(j.singular_values().max());
        }
    }
    assert!((bound - worst).abs() < 1e-6 * worst, "{bound} vs {worst}");
    // A plate in the hand moves faster than a metre per radian somewhere, and no point of
    // the arm faster than its reach allows.
    assert!(bound > 0.5 && bound < 3.0, "{bound}");
    assert_eq!(lever_bound(panda, object.link, &[], &configurations), 0.0);
}

#[test]
fn against_a_cloud_the_object_is_seen_over_every_point_and_the_links_at_their_nearest() {
    use fields::ConfigDistanceField;
    let r = robot();
    let panda = &r.panda;
    let (object, _) = plate();
    let bare = Cdf::new(small_data().clone()).unwrap();
    let held = HeldByLever {
        bare: &bare,
        panda,
        object: &object,
        lever: 1.1,
    };
    let meshes = kinematics_panda::RobotMeshes::new(panda).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
    for _ in 0..10 {
        let q = near_ready(&mut rng);
        let poses = panda.forward_kinematics(&q);
        let frame = poses.get(object.link) * object.link_from_object;
        // Points around the plate and in the bare field's grid.
        let mut points: Vec<Point3<f64>> = (0..30)
            .map(|_| {
                frame.transform_point(&Point3::new(
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-0.15..0.15),
                ))
            })
            .collect();
        points.extend((0..30).map(|_| {
            let (rr, z, a) = (
                rng.random_range(0.46..0.54),
                rng.random_range(0.36..0.44),
                rng.random_range(-0.3..0.3),
            );
            Point3::new(rr * f64::cos(a), rr * f64::sin(a), z)
        }));
        let nearest =
            kinematics_panda::NearestFirstCloud::new(&meshes, points.clone(), 8, 1).unwrap();
        let links = crate::CdfNearestFirst {
            cdf: &bare,
            panda,
            hulls: &r.hulls,
            cloud: &nearest,
        };
        let field = crate::HeldCloud {
            held: &held,
            links,
            points: &points,
        };
        let (d, g, h) = field.distance_grad_hess_q(&q);
        // Independently: the least object term over every point, against the links' field.
        let object = points
            .iter()
            .filter_map(|p| held.object_jet(p, &q))
            .min_by(|a, b| a.distance.total_cmp(&b.distance))
            .unwrap();
        let (ld, lg, lh) = links.distance_grad_hess_q(&q);
        if object.distance < ld {
            assert!((d - object.distance).abs() < 1e-12, "{d} vs {object:?}");
            assert!((g - object.grad).norm() < 1e-12 && (h - object.hess).norm() < 1e-9);
        } else {
            assert_eq!((d, g, h), (ld, lg, lh));
        }
        assert_eq!(field.distance_and_grad_q(&q).0, d);
    }
}
