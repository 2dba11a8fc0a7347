//! The exact distance's gradient against finite differences, the symmetry about joint 1, the
//! projection onto the touching set, the data's determinism, and the field against an
//! independent minimum, its own finite differences and its landing on touching configurations.

use std::sync::OnceLock;

use fields::{ConfigDistanceField, Vector};
use kinematics_panda::{ARM_JOINTS, Panda, RobotHulls, RobotMeshes};
use nalgebra::{Point3, Rotation3, Vector3};
use proptest::prelude::*;

use crate::{
    Cdf, CdfCloud, CdfConfig, CdfData, CdfError, NO_TOUCH, contacts, piece_distance,
    project_to_touching, reference_distance,
};

type Q = Vector<ARM_JOINTS>;

pub(crate) struct Robot {
    pub(crate) panda: Panda,
    pub(crate) hulls: RobotHulls,
}

pub(crate) fn robot() -> &'static Robot {
    static R: OnceLock<Robot> = OnceLock::new();
    R.get_or_init(|| {
        let panda = Panda::new();
        let hulls = RobotHulls::new(&RobotMeshes::new(&panda).unwrap()).unwrap();
        Robot { panda, hulls }
    })
}

fn q(values: [f64; ARM_JOINTS]) -> Q {
    robot().panda.config(&values).unwrap()
}

pub(crate) fn ready() -> Q {
    q([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
}

/// A small grid in front of the robot, 3 × 3 nodes, a few starts each.
fn small() -> CdfConfig {
    CdfConfig {
        r: [0.45, 0.55],
        z: [0.35, 0.45],
        spacing: 0.05,
        starts: 8,
        ..CdfConfig::default()
    }
}

pub(crate) fn small_data() -> &'static CdfData {
    static D: OnceLock<CdfData> = OnceLock::new();
    D.get_or_init(|| {
        let r = robot();
        CdfData::generate(&r.panda, &r.hulls, &small(), |_, _| {}).unwrap()
    })
}

/// The signed distance from `p` to contact `c`'s piece at `q`, and its gradient.
fn distance(c: usize, q: &Q, p: &Point3<f64>) -> (f64, Option<Q>) {
    let r = robot();
    let poses = r.panda.forward_kinematics(q);
    let contact = contacts(&r.panda, &r.hulls)[c];
    piece_distance(&r.panda, &r.hulls, &poses, &contact, p)
}

#[test]
fn the_contacts_are_the_moving_pieces_with_their_joint_prefixes() {
    let r = robot();
    let cs = contacts(&r.panda, &r.hulls);
    // Links 1 to 7, the hand and two fingers; the base is left out.
    assert_eq!(cs.len(), 10, "{cs:?}");
    let joints: Vec<usize> = cs.iter().map(|c| c.joints).collect();
    assert_eq!(joints, [1, 2, 3, 4, 5, 6, 7, 7, 7, 7]);
}

#[test]
fn the_distance_gradient_in_the_joints_is_the_finite_difference() {
    let configs = [ready(), q([0.4, 0.3, -0.5, -1.8, 0.6, 2.0, -0.3])];
    let points = [
        Point3::new(0.5, 0.1, 0.4),
        Point3::new(0.2, -0.3, 0.7),
        Point3::new(-0.1, 0.2, 0.3),
    ];
    let n = contacts(&robot().panda, &robot().hulls).len();
    let mut checked = 0;
    for qc in &configs {
        for p in &points {
            for c in 0..n {
                let (_, Some(g)) = distance(c, qc, p) else {
                    continue;
                };
                let h = 1e-6;
                for i in 0..ARM_JOINTS {
                    let mut up = *qc;
                    up[i] += h;
                    let mut down = *qc;
                    down[i] -= h;
                    let fd = (distance(c, &up, p).0 - distance(c, &down, p).0) / (2.0 * h);
                    assert!(
                        (fd - g[i]).abs() < 1e-5,
                        "contact {c}, joint {i}: {fd} vs {}",
                        g[i]
                    );
                }
                checked += 1;
            }
        }
    }
    assert!(checked >= 50, "{checked}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// Turning joint 1 by `φ` turns every piece about the base's z axis: the distance to the
    /// point turned with it does not change.
    #[test]
    fn turning_joint_1_turns_the_pieces_about_the_base_axis(
        phi in -1.0..1.0f64, x in -0.6..0.6f64, y in -0.6..0.6f64, z in 0.0..0.9f64,
        c in 0..10usize,
    ) {
        let qc = q([0.3, 0.2, -0.4, -1.9, 0.5, 1.8, 0.2]);
        let mut turned = qc;
        turned[0] += phi;
        let p = Point3::new(x, y, z);
        let rp = Rotation3::from_axis_angle(&Vector3::z_axis(), phi) * p;
        let (a, _) = distance(c, &qc, &p);
        let (b, _) = distance(c, &turned, &rp);
        prop_assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }
}

#[test]
fn projected_configurations_touch_the_point_within_the_limits() {
    let r = robot();
    let cs = contacts(&r.panda, &r.hulls);
    let p = Point3::new(0.45, -0.1, 0.35);
    let mut reached = 0;
    for (k, c) in cs.iter().enumerate() {
        let got = project_to_touching(&r.panda, &r.hulls, c, &p, &ready(), 1e-5, 60, 0.3);
        let Some(qt) = got else { continue };
        reached += 1;
        assert!(distance(k, &qt, &p).0.abs() <= 1e-5);
        for i in 0..ARM_JOINTS {
            let [lo, hi] = r.panda.limits()[i];
            assert!(qt[i] >= lo && qt[i] <= hi);
            // Only the prefix moves.
            if i >= c.joints {
                assert_eq!(qt[i], ready()[i]);
            }
        }
    }
    assert!(
        reached >= 6,
        "{reached} of {} pieces reached the point",
        cs.len()
    );
}

#[test]
fn the_data_are_the_same_on_one_and_two_threads_and_differ_by_seed() {
    let r = robot();
    let config = CdfConfig {
        starts: 3,
        ..small()
    };
    let on = |threads: usize, config: &CdfConfig| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| CdfData::generate(&r.panda, &r.hulls, config, |_, _| {}).unwrap())
    };
    let one = on(1, &config);
    assert!(one.stored() > 50, "{} prefixes", one.stored());
    assert_eq!(one, on(2, &config));
    assert_ne!(one, on(1, &CdfConfig { seed: 7, ..config }));
}

#[test]
fn bad_configurations_points_and_data_are_refused() {
    let r = robot();
    for bad in [
        CdfConfig {
            spacing: 0.0,
            ..small()
        },
        CdfConfig {
            r: [0.5, 0.4],
            ..small()
        },
        CdfConfig {
            z: [f64::NAN, 1.0],
            ..small()
        },
        CdfConfig {
            starts: 0,
            ..small()
        },
        CdfConfig {
            r: [-0.1, 0.4],
            ..small()
        },
    ] {
        assert!(matches!(
            CdfData::generate(&r.panda, &r.hulls, &bad, |_, _| {}),
            Err(CdfError::Config(_))
        ));
    }
    let cdf = Cdf::new(small_data().clone()).unwrap();
    let p = Point3::new(0.5, 0.0, 0.4);
    assert!(matches!(
        cdf.unsigned(&Point3::new(f64::NAN, 0.0, 0.0), &ready()),
        Err(CdfError::NonFinite(_))
    ));
    let mut nan = ready();
    nan[3] = f64::INFINITY;
    assert!(matches!(
        cdf.unsigned(&p, &nan),
        Err(CdfError::NonFinite(_))
    ));
    // Beyond the grid nothing is known.
    let far = cdf.unsigned(&Point3::new(2.0, 0.0, 0.4), &ready()).unwrap();
    assert_eq!(far.distance, NO_TOUCH);
    assert_eq!(far.grad, Q::zeros());
    let mut broken = small_data().clone();
    broken.nodes.pop();
    assert!(matches!(Cdf::new(broken), Err(CdfError::Mismatch(_))));
}

/// The minimum distance from `q` to node `k`'s stored prefixes turned by `phi`, by trying
/// every one (an independent computation of the field at a node).
fn brute_force(data: &CdfData, k: usize, q: &Q, phi: f64) -> f64 {
    let [lo, hi] = data.limits[0];
    let mut best = f64::INFINITY;
    for set in &data.nodes[k] {
        for s in 0..set.len() {
            let z = set.prefix(s);
            for turn in [-1.0, 0.0, 1.0] {
                let z0 = z[0] + phi + turn * std::f64::consts::TAU;
                if !(lo..=hi).contains(&z0) {
                    continue;
                }
                let mut d = Q::zeros();
                d[0] = q[0] - z0;
                for i in 1..set.joints {
                    d[i] = q[i] - z[i];
                }
                best = best.min(d.norm());
            }
        }
    }
    best
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    /// The ordered search of a node's prefixes finds the same minimum as trying every one,
    /// for configurations anywhere within the limits (joint 1 up to them, where turned
    /// copies leave the limits) and any angle.
    #[test]
    fn the_ordered_search_finds_the_minimum_over_every_stored_prefix(
        u in proptest::array::uniform7(0.0..=1.0f64), phi in -3.2..3.2f64, node in 0..9usize,
    ) {
        let data = small_data();
        let cdf = fast_field();
        let mut qc = Q::zeros();
        for (i, [lo, hi]) in data.limits.iter().enumerate() {
            qc[i] = lo + u[i] * (hi - lo);
        }
        let expect = brute_force(data, node, &qc, phi);
        let got = cdf.nearest(node, &qc, phi).map_or(f64::INFINITY, |n| n.0);
        prop_assert!(
            (got - expect).abs() <= 1e-12 * (1.0 + expect) || got == expect,
            "{got} vs {expect}"
        );
    }
}

/// The field of [`small_data`], made once.
fn fast_field() -> &'static Cdf {
    static F: OnceLock<Cdf> = OnceLock::new();
    F.get_or_init(|| Cdf::new(small_data().clone()).unwrap())
}

#[test]
fn at_a_node_the_field_is_the_nearest_stored_touching_prefix_and_lands_on_it() {
    let r = robot();
    let data = small_data();
    let cdf = Cdf::new(data.clone()).unwrap();
    let node = 4; // the middle one: r = 0.5, z = 0.4
    let at = data.grid.point(node);
    assert!((at - Point3::new(0.5, 0.0, 0.4)).norm() < 1e-12);
    let cs = contacts(&r.panda, &r.hulls);
    for (phi, qc) in [
        (0.0, ready()),
        (0.7, q([0.9, 0.1, 0.3, -2.0, 0.2, 1.9, 0.5])),
        (-1.2, q([-1.0, 0.4, -0.2, -1.6, -0.4, 2.3, -0.6])),
    ] {
        // The node's point turned by φ about the base axis (on the node in (r, z) up to
        // rounding).
        let p = Point3::new(0.5 * f64::cos(phi), 0.5 * f64::sin(phi), 0.4);
        let jet = cdf.unsigned(&p, &qc).unwrap();
        let expect = brute_force(data, node, &qc, phi);
        assert!(
            (jet.distance - expect).abs() < 1e-9,
            "{} vs {expect}",
            jet.distance
        );
        assert!((jet.grad.norm() - 1.0).abs() < 1e-9);
        // q − Γ∇Γ touches p: some piece is within the projection's tolerance of it.
        let landed = qc - jet.grad * jet.distance;
        let nearest = (0..cs.len())
            .map(|c| distance(c, &landed, &p).0.abs())
            .fold(f64::INFINITY, f64::min);
        assert!(nearest <= data.config.tolerance + 1e-6, "{nearest} m");
    }
}

#[test]
fn the_gradient_and_hessian_are_the_finite_differences_of_the_field() {
    // Each estimate; a small trust so that the plane's distance grows back beyond it.
    for estimate in [
        crate::Estimate::Point,
        crate::Estimate::Plane,
        crate::Estimate::Trusted(0.05),
    ] {
        let cdf = Cdf::new(small_data().clone())
            .unwrap()
            .with_estimate(estimate);
        finite_differences(&cdf);
    }
}

fn finite_differences(cdf: &Cdf) {
    // Between the nodes, so four of them are blended.
    let p = Point3::new(0.47 * f64::cos(0.3), 0.47 * f64::sin(0.3), 0.38);
    for qc in [ready(), q([0.5, 0.2, -0.3, -2.1, 0.4, 2.0, 0.1])] {
        let jet = cdf.unsigned(&p, &qc).unwrap();
        assert!(jet.distance > 0.0 && jet.distance < NO_TOUCH);
        let h = 1e-6;
        for i in 0..ARM_JOINTS {
            let (mut up, mut down) = (qc, qc);
            up[i] += h;
            down[i] -= h;
            let (a, b) = (
                cdf.unsigned(&p, &up).unwrap(),
                cdf.unsigned(&p, &down).unwrap(),
            );
            let fd = (a.distance - b.distance) / (2.0 * h);
            assert!(
                (fd - jet.grad[i]).abs() < 1e-6,
                "∂{i}: {fd} vs {}",
                jet.grad[i]
            );
            let fd_h = (a.grad - b.grad) / (2.0 * h);
            for j in 0..ARM_JOINTS {
                assert!(
                    (fd_h[j] - jet.hess[(j, i)]).abs() < 1e-4,
                    "∂²{j}{i}: {} vs {}",
                    fd_h[j],
                    jet.hess[(j, i)]
                );
            }
        }
    }
}

#[test]
fn the_cloud_field_is_the_signed_minimum_over_its_points() {
    let r = robot();
    let cdf = Cdf::new(small_data().clone()).unwrap();
    let qc = ready();
    let poses = r.panda.forward_kinematics(&qc);
    let posed = r.hulls.posed(&poses);
    // Points around the grid, and one inside the robot (the middle of link 4's box) if the
    // grid holds it.
    let points: Vec<Point3<f64>> = (0..12)
        .map(|k| {
            let a = -0.6 + 0.1 * k as f64;
            Point3::new(0.5 * a.cos(), 0.5 * a.sin(), 0.36 + 0.007 * k as f64)
        })
        .collect();
    let cloud = CdfCloud {
        cdf: &cdf,
        panda: &r.panda,
        hulls: &r.hulls,
        points: &points,
    };
    let (d, g, _) = cloud.distance_grad_hess_q(&qc);
    let each: Vec<f64> = points
        .iter()
        .map(|p| {
            let u = cdf.unsigned(p, &qc).unwrap().distance;
            if posed.point_distance(p).0 < 0.0 {
                -u
            } else {
                u
            }
        })
        .collect();
    let min = each.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(d, min);
    // A blend of unit gradients: never longer than 1.
    println!("Γ = {d} rad, |∇Γ| = {}", g.norm());
    assert!(g.norm() <= 1.0 + 1e-12);
    // A point inside a piece is negative: the middle node's point, with the robot at a
    // stored touching configuration moved 5 mrad against its normal, into the point (one
    // where the piece goes at least 1 mm deep: some contacts only graze an edge of a hull).
    let data = small_data();
    let node = data.grid.point(4);
    let into = data.nodes[4]
        .iter()
        .zip(&data.contacts)
        .flat_map(|(set, c)| (0..set.len()).map(move |s| (set, c, s)))
        .find_map(|(set, c, s)| {
            let mut qq = ready();
            for i in 0..set.joints {
                qq[i] = set.prefix(s)[i] - 0.005 * set.normal(s)[i];
            }
            let pose = r
                .hulls
                .piece_pose(c.piece, &r.panda.forward_kinematics(&qq));
            (r.hulls.piece_point_distance(c.piece, &pose, &node).0 < -0.001).then_some(qq)
        })
        .expect("a stored configuration that moves into the point");
    let one = [node];
    let (d_into, _, _) = CdfCloud {
        points: &one,
        ..cloud
    }
    .distance_grad_hess_q(&into);
    assert!(d_into < 0.0, "{d_into}");
    let none: Vec<Point3<f64>> = Vec::new();
    let empty = CdfCloud {
        points: &none,
        ..cloud
    };
    assert_eq!(empty.distance_grad_hess_q(&qc).0, f64::INFINITY);
}

#[test]
fn the_reference_lands_on_a_configuration_touching_the_point() {
    let r = robot();
    let data = small_data();
    let cdf = Cdf::new(data.clone()).unwrap();
    let p = data.grid.point(4);
    let cs = contacts(&r.panda, &r.hulls);
    for qc in [ready(), q([0.6, 0.3, -0.2, -1.8, 0.3, 2.1, 0.2])] {
        let (d, t) = reference_distance(&r.panda, &r.hulls, &p, &qc, 16, 0.5, 3).unwrap();
        let nearest = (0..cs.len())
            .map(|c| distance(c, &t, &p).0.abs())
            .fold(f64::INFINITY, f64::min);
        assert!(nearest <= 1e-5, "{nearest}");
        let field = cdf.unsigned(&p, &qc).unwrap().distance;
        println!("reference {d:.3} rad, field {field:.3} rad");
        // Both are distances to touching configurations; the field's are a few stored ones.
        assert!(d > 0.0 && field > 0.0);
    }
}

#[test]
fn the_stored_normals_and_the_tangent_plane_estimate_are_right_to_first_order() {
    let data = small_data();
    let point = Cdf::new(data.clone()).unwrap();
    let plane = point.clone().with_estimate(crate::Estimate::Plane);
    let node = 4;
    let p = data.grid.point(node);
    let mut checked = 0;
    for (c, set) in data.nodes[node].iter().enumerate() {
        if set.is_empty() {
            continue;
        }
        // Every stored normal is a unit vector.
        for s in 0..set.len() {
            let n: f64 = set.normal(s).iter().map(|v| v * v).sum();
            assert!((n - 1.0).abs() < 1e-9);
        }
        // Step 0.02 rad off the first stored configuration along its normal.
        let mut z = ready();
        for i in 0..set.joints {
            z[i] = set.prefix(0)[i];
        }
        let eps = 0.02;
        let mut qc = z;
        for i in 0..set.joints {
            qc[i] += eps * set.normal(0)[i];
        }
        let (_, g) = distance(c, &z, &p);
        let slope = g.unwrap().norm();
        let (d, _) = distance(c, &qc, &p);
        // The piece moves away by ε |∇d| to first order: the normal is the right one.
        assert!(
            (d - eps * slope).abs() < 0.1 * eps * slope,
            "{d} vs {}",
            eps * slope
        );
        let (a, b) = (
            point.unsigned(&p, &qc).unwrap(),
            plane.unsigned(&p, &qc).unwrap(),
        );
        assert!(a.distance <= eps + 1e-12 && b.distance <= a.distance + 1e-12);
        assert!((b.grad.norm() - 1.0).abs() < 1e-9);
        assert_eq!(b.hess, nalgebra::SMatrix::<f64, 7, 7>::zeros());
        // Its landing is on the tangent plane: the piece is far nearer the point there.
        let landed = qc - b.grad * b.distance;
        let (d_landed, _) = distance(c, &landed, &p);
        assert!(d_landed.abs() < 0.1 * d.abs(), "{d_landed} after {d}");
        checked += 1;
    }
    assert!(checked >= 4, "{checked} pieces checked");
}

#[test]
fn holding_an_object_makes_only_its_sets_and_gives_the_data_of_the_robot_holding_it() {
    let r = robot();
    let config = CdfConfig {
        starts: 4,
        ..small()
    };
    let bare = CdfData::generate(&r.panda, &r.hulls, &config, |_, _| {}).unwrap();
    let mut held = r.hulls.clone();
    held.hold(kinematics_panda::Held {
        name: "plate".into(),
        link: r.panda.link("panda_hand").unwrap(),
        link_from_object: kinematics_panda::Pose::translation(0.0, 0.0, 0.12),
        shape: parry3d_f64::shape::SharedShape::cylinder(0.005, 0.11),
    })
    .unwrap();
    let full = CdfData::generate(&r.panda, &held, &config, |_, _| {}).unwrap();
    let extended = bare.holding(&r.panda, &held, |_, _| {}).unwrap();
    assert_eq!(extended, full);
    assert_eq!(full.contacts.len(), bare.contacts.len() + 1);
    // The plate's own sets are there, and the hand's lost the configurations at which the
    // plate holds the point.
    let plate: usize = full.nodes.iter().map(|n| n[10].len()).sum();
    assert!(plate > 0, "the plate touches no node");
    let hand = |d: &CdfData| d.nodes.iter().map(|n| n[7].len()).sum::<usize>();
    assert!(hand(&full) <= hand(&bare));
    // Another robot's data are refused.
    assert!(matches!(
        full.holding(&r.panda, &r.hulls, |_, _| {}),
        Err(CdfError::Mismatch(_))
    ));
}
