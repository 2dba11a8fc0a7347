//! The robot distance field: fit quality, joint gradients and Hessians against finite
//! differences.

use super::*;
use crate::{RdfConfig, RobotMeshes, RobotSdf};
use std::sync::OnceLock;

/// A small fit (n = 6, 3 000 samples per link) shared by the tests.
pub(super) fn fitted() -> &'static (Panda, RobotMeshes, RobotSdf) {
    static FIT: OnceLock<(Panda, RobotMeshes, RobotSdf)> = OnceLock::new();
    FIT.get_or_init(|| {
        let p = Panda::new();
        let meshes = RobotMeshes::new(&p).unwrap();
        let config = RdfConfig {
            n: 6,
            near_samples: 2_000,
            uniform_samples: 1_000,
            ..RdfConfig::default()
        };
        let (rdf, fits) = RobotSdf::fit(&meshes, &config, |_, _| {}).unwrap();
        assert_eq!(fits.len(), 11);
        (p, meshes, rdf)
    })
}

pub(super) fn ready() -> Vector<ARM_JOINTS> {
    Panda::new()
        .config(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
        .unwrap()
}

#[test]
fn the_fitted_field_follows_the_meshes_near_the_surface() {
    let (p, meshes, rdf) = fitted();
    let poses = p.forward_kinematics(&ready());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    use rand::{Rng, SeedableRng};
    let (mut sum, mut count) = (0.0, 0);
    while count < 2000 {
        let x = Point3::new(
            rng.random_range(-0.3..0.8),
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.05..1.1),
        );
        let (exact, _) = meshes.distance(&poses, &x);
        if exact.abs() < 0.03 {
            sum += (rdf.query(p, &poses, &x).distance - exact).abs();
            count += 1;
        }
    }
    let mae = sum / count as f64;
    eprintln!(
        "n = 6 near-surface MAE: {:.2} mm over {count} points",
        1e3 * mae
    );
    // n = 6 is coarse (the benchmark fit uses n = 14); it must still be within a few mm.
    assert!(mae < 0.006, "near-surface MAE {mae} m");
}

#[test]
fn gradients_match_finite_differences_of_the_learned_field() {
    let (p, _, rdf) = fitted();
    let q0 = ready();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    use rand::{Rng, SeedableRng};
    let mut checked = 0;
    while checked < 40 {
        let q = q0 + Vector::<ARM_JOINTS>::from_fn(|_, _| rng.random_range(-0.3..0.3));
        let x = Point3::new(
            rng.random_range(0.0..0.7),
            rng.random_range(-0.3..0.3),
            rng.random_range(0.1..0.9),
        );
        let poses = p.forward_kinematics(&q);
        let r = rdf.query(p, &poses, &x);
        if r.distance > 0.15 {
            continue;
        }
        let h = 1e-6;
        let value = |q: &Vector<ARM_JOINTS>, x: &Point3<f64>| {
            let r2 = rdf.query(p, &p.forward_kinematics(q), x);
            (r2.distance, r2.link)
        };
        // Skip points where the closest link changes within the stencil (min is a kink).
        let mut stable = true;
        let mut g_fd = Vector::<ARM_JOINTS>::zeros();
        for i in 0..ARM_JOINTS {
            let (mut qp, mut qm) = (q, q);
            qp[i] += h;
            qm[i] -= h;
            let ((vp, lp), (vm, lm)) = (value(&qp, &x), value(&qm, &x));
            stable &= lp == r.link && lm == r.link;
            g_fd[i] = (vp - vm) / (2.0 * h);
        }
        let mut gx_fd = Vector3::zeros();
        for i in 0..3 {
            let (mut xp, mut xm) = (x, x);
            xp[i] += h;
            xm[i] -= h;
            let ((vp, lp), (vm, lm)) = (value(&q, &xp), value(&q, &xm));
            stable &= lp == r.link && lm == r.link;
            gx_fd[i] = (vp - vm) / (2.0 * h);
        }
        if !stable {
            continue;
        }
        assert!((r.grad_q - g_fd).norm() < 1e-6, "{} vs {}", r.grad_q, g_fd);
        assert!(
            (r.grad_x - gx_fd).norm() < 1e-6,
            "{} vs {}",
            r.grad_x,
            gx_fd
        );
        checked += 1;
    }
}

#[test]
fn the_joint_hessian_matches_finite_differences_of_the_gradient() {
    let (p, _, rdf) = fitted();
    let q0 = ready();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    use rand::{Rng, SeedableRng};
    let mut checked = 0;
    while checked < 30 {
        let q = q0 + Vector::<ARM_JOINTS>::from_fn(|_, _| rng.random_range(-0.4..0.4));
        let x = Point3::new(
            rng.random_range(0.0..0.7),
            rng.random_range(-0.3..0.3),
            rng.random_range(0.1..0.9),
        );
        let jet = rdf.query_with_hessian(p, &p.forward_kinematics(&q), &x);
        if jet.query.distance > 0.15 {
            continue;
        }
        let h = 1e-6;
        let mut stable = true;
        let mut h_fd = Matrix::<ARM_JOINTS>::zeros();
        for j in 0..ARM_JOINTS {
            let (mut qp, mut qm) = (q, q);
            qp[j] += h;
            qm[j] -= h;
            let rp = rdf.query(p, &p.forward_kinematics(&qp), &x);
            let rm = rdf.query(p, &p.forward_kinematics(&qm), &x);
            stable &= rp.link == jet.query.link && rm.link == jet.query.link;
            h_fd.set_column(j, &((rp.grad_q - rm.grad_q) / (2.0 * h)));
        }
        if !stable {
            continue;
        }
        let scale = 1.0 + jet.hess_q.norm();
        assert!(
            (jet.hess_q - h_fd).norm() < 1e-5 * scale,
            "{}\nvs\n{}",
            jet.hess_q,
            h_fd
        );
        checked += 1;
    }
}

#[test]
fn the_cloud_distance_is_a_configuration_distance_field() {
    use fields::ConfigDistanceField;
    let (p, _, rdf) = fitted();
    let points = [
        Point3::new(0.45, 0.1, 0.35),
        Point3::new(0.3, -0.25, 0.6),
        Point3::new(0.1, 0.3, 0.8),
    ];
    let field = crate::RobotCloudDistance {
        panda: p,
        rdf,
        points: &points,
        parallel: false,
        runs: None,
    };
    let q = ready() + Vector::<ARM_JOINTS>::from_fn(|i, _| 0.05 * i as f64);
    let (v, g, hm) = field.distance_grad_hess_q(&q);
    let (v2, g2) = field.distance_and_grad_q(&q);
    assert_eq!((v, g), (v2, g2));
    // The minimum over the points and links, and its gradient by FD.
    let poses = p.forward_kinematics(&q);
    let each: Vec<f64> = points
        .iter()
        .map(|x| rdf.query(p, &poses, x).distance)
        .collect();
    assert_eq!(v, each.iter().copied().fold(f64::INFINITY, f64::min));
    let g_fd = fields::fd::gradient(|q| field.distance_and_grad_q(q).0, &q, 1e-6);
    assert!((g - g_fd).norm() < 1e-6, "{g} vs {g_fd}");
    assert!((hm - hm.transpose()).norm() < 1e-12);
    let empty = crate::RobotCloudDistance {
        panda: p,
        rdf,
        points: &[],
        parallel: false,
        runs: None,
    };
    assert_eq!(empty.distance_and_grad_q(&q).0, f64::INFINITY);
}

fn scene(rng: &mut rand_chacha::ChaCha8Rng, count: usize) -> Vec<Point3<f64>> {
    use rand::Rng;
    (0..count)
        .map(|_| {
            Point3::new(
                rng.random_range(-0.6..0.9),
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.1..1.2),
            )
        })
        .collect()
}

#[test]
fn nearest_first_picks_the_point_nearest_to_the_surface_samples() {
    use rand::{Rng, SeedableRng};
    let (p, meshes, _) = fitted();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let cloud = crate::NearestFirstCloud::new(meshes, scene(&mut rng, 500), 8, 1).unwrap();
    assert_eq!(cloud.samples().len(), 8 * meshes.links().len());
    for _ in 0..5 {
        let q = ready() + Vector::<ARM_JOINTS>::from_fn(|_, _| rng.random_range(-0.5..0.5));
        let poses = p.forward_kinematics(&q);
        let (k, d) = cloud.nearest(&poses);
        // Brute force over every sample and point.
        let mut best = (usize::MAX, f64::INFINITY);
        for (link, s) in cloud.samples() {
            let x = poses.get(*link).transform_point(s);
            for (i, y) in cloud.points().iter().enumerate() {
                let e = (x - y).norm();
                if e < best.1 {
                    best = (i, e);
                }
            }
        }
        assert_eq!(k, best.0);
        assert!((d - best.1).abs() < 1e-12, "{d} vs {}", best.1);
    }
}

#[test]
fn nearest_first_never_reports_less_than_the_exact_minimum() {
    use fields::ConfigDistanceField;
    use rand::{Rng, SeedableRng};
    let (p, meshes, rdf) = fitted();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    let cloud = crate::NearestFirstCloud::new(meshes, scene(&mut rng, 300), 16, 2).unwrap();
    let field = crate::NearestFirstDistance {
        panda: p,
        rdf,
        cloud: &cloud,
    };
    let exact = crate::RobotCloudDistance {
        panda: p,
        rdf,
        points: cloud.points(),
        parallel: false,
        runs: None,
    };
    let qs: Vec<Vector<ARM_JOINTS>> = (0..8)
        .map(|_| ready() + Vector::<ARM_JOINTS>::from_fn(|_, _| rng.random_range(-0.5..0.5)))
        .collect();
    let e = field.exactness(&qs);
    assert_eq!(e.configurations, 8);
    // Recounted independently: the exact search's point against the chosen one, and the
    // largest excess of the chosen point's distance.
    let (mut differ, mut excess) = (0, 0.0f64);
    for q in &qs {
        let poses = p.forward_kinematics(q);
        let (k, r) = rdf.cloud_query(p, &poses, cloud.points()).unwrap();
        differ += usize::from(k != field.chosen(q));
        excess = excess.max(field.distance_and_grad_q(q).0 - r.distance);
    }
    assert_eq!(e.other_point, differ);
    assert_eq!(e.max_excess, excess);
    for q in &qs {
        let (v, g, h) = field.distance_grad_hess_q(q);
        let (v2, g2) = field.distance_and_grad_q(q);
        assert_eq!((v, g), (v2, g2));
        assert!(v >= exact.distance_and_grad_q(q).0 - 1e-15);
        // The field at the chosen point, and its gradient by FD where the choice is
        // stable.
        let k = field.chosen(q);
        let poses = p.forward_kinematics(q);
        assert_eq!(v, rdf.query(p, &poses, &cloud.points()[k]).distance);
        let fixed = |q: &Vector<ARM_JOINTS>| {
            rdf.query(p, &p.forward_kinematics(q), &cloud.points()[k])
                .distance
        };
        let g_fd = fields::fd::gradient(fixed, q, 1e-6);
        assert!((g - g_fd).norm() < 1e-6 * (1.0 + g.norm()), "{g} vs {g_fd}");
        assert!((h - h.transpose()).norm() < 1e-12);
    }
    // With one point there is nothing to choose: exactly the exact search.
    let one =
        crate::NearestFirstCloud::new(meshes, vec![Point3::new(0.4, 0.1, 0.3)], 4, 0).unwrap();
    let single = crate::NearestFirstDistance {
        panda: p,
        rdf,
        cloud: &one,
    };
    let exact_one = crate::RobotCloudDistance {
        panda: p,
        rdf,
        points: one.points(),
        parallel: false,
        runs: None,
    };
    assert_eq!(
        single.distance_and_grad_q(&qs[0]),
        exact_one.distance_and_grad_q(&qs[0])
    );
    let e1 = single.exactness(&qs);
    assert_eq!((e1.other_point, e1.max_excess), (0, 0.0));
}

#[test]
fn a_held_objects_samples_let_nearest_first_choose_the_point_nearest_to_it() {
    let (p, meshes, _) = fitted();
    let poses = p.forward_kinematics(&ready());
    let hand = p.link("panda_hand").unwrap();
    // A point 60 cm beyond the hand, where a long held object would reach, and one 5 cm from
    // the robot's elbow: without the object's samples the elbow's point is the nearest.
    let tip = Point3::new(0.0, 0.0, 0.6);
    let far = poses.get(hand).transform_point(&tip);
    let elbow = poses
        .get(p.link("panda_link4").unwrap())
        .transform_point(&Point3::new(0.0, 0.0, 0.12));
    let mut cloud = crate::NearestFirstCloud::new(meshes, vec![far, elbow], 8, 1).unwrap();
    assert_eq!(cloud.nearest(&poses).0, 1);
    cloud.add_samples(hand, [tip]).unwrap();
    let (k, d) = cloud.nearest(&poses);
    assert_eq!(k, 0);
    assert!(d < 1e-12, "{d}");
    let before = cloud.samples().len();
    assert!(
        cloud
            .add_samples(hand, [Point3::new(f64::NAN, 0.0, 0.0)])
            .is_err()
    );
    assert_eq!(cloud.samples().len(), before);
}

#[test]
fn a_bad_cloud_is_a_typed_error() {
    let (_, meshes, _) = fitted();
    assert!(matches!(
        crate::NearestFirstCloud::new(meshes, vec![], 4, 0),
        Err(PandaError::EmptyCloud)
    ));
    let nan = vec![Point3::new(0.1, 0.2, 0.3), Point3::new(0.0, f64::NAN, 0.0)];
    assert!(matches!(
        crate::NearestFirstCloud::new(meshes, nan, 4, 0),
        Err(PandaError::NonFinitePoint { index: 1 })
    ));
    assert!(crate::NearestFirstCloud::new(meshes, vec![Point3::origin()], 0, 0).is_err());
}

/// `n` seeded points around the robot's workspace.
fn random_cloud(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> Vec<Point3<f64>> {
    use rand::Rng;
    (0..n)
        .map(|_| {
            Point3::new(
                rng.random_range(-0.6..0.9),
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.1..1.2),
            )
        })
        .collect()
}

/// The learned distance at `x` by evaluating every link, no bounds.
fn brute_force(rdf: &RobotSdf, poses: &crate::Poses, x: &Point3<f64>) -> f64 {
    rdf.links()
        .iter()
        .map(|l| rdf.link_distance(poses, l, x).0)
        .fold(f64::INFINITY, f64::min)
}

/// Link fields the search evaluates for one point with no cutoff: in the order of their
/// bounds, while the bound is below the best value so far (recomputed here from the bounds
/// and the link fields).
fn visited(rdf: &RobotSdf, poses: &crate::Poses, x: &Point3<f64>) -> Vec<usize> {
    let mut order: Vec<(f64, usize)> = (0..rdf.links().len())
        .map(|k| (rdf.link_bound(poses, k, x), k))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut best, mut out) = (f64::INFINITY, Vec::new());
    for (lb, k) in order {
        if lb >= best {
            break;
        }
        out.push(k);
        best = best.min(rdf.link_distance(poses, &rdf.links()[k], x).0);
    }
    out
}

#[test]
fn link_bounds_never_exceed_the_link_fields_and_are_tight_near_them() {
    let (p, _, rdf) = fitted();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    use rand::{Rng, SeedableRng};
    let poses = p.forward_kinematics(&ready());
    let (mut inside, mut outside) = (0, 0);
    // The gaps below the field outside the boxes: of these bounds and of the box's
    // smallest face weight (what the search pruned with before, decision 0010).
    let (mut gap, mut gap_face_floor) = (0.0, 0.0);
    for (k, link) in rdf.links().iter().enumerate() {
        let (lo, hi) = (link.field.lower(), link.field.upper());
        let pose = poses.get(link.link);
        let n = link.field.n();
        let w = link.field.weights();
        let face_floor = (0..w.len())
            .filter(|&i| {
                [i / (n * n), (i / n) % n, i % n]
                    .iter()
                    .any(|&a| a == 0 || a == n - 1)
            })
            .map(|i| w[i])
            .fold(f64::INFINITY, f64::min);
        for _ in 0..400 {
            // Link coordinates in the box grown by half its size on every side.
            let y = Vector::<3>::from_fn(|a, _| {
                let s = hi[a] - lo[a];
                rng.random_range(lo[a] - 0.5 * s..hi[a] + 0.5 * s)
            });
            let x = pose * Point3::from(y);
            let bound = rdf.link_bound(&poses, k, &x);
            let value = rdf.link_distance(&poses, link, &x).0;
            assert!(
                bound <= value,
                "link {k}: bound {bound} above the field {value}"
            );
            if link.field.contains(&y) {
                inside += 1;
            } else {
                outside += 1;
                let c = y.zip_zip_map(&lo, &hi, |v, l, u| v.clamp(l, u));
                let old = (y - c).norm() + face_floor;
                assert!(bound >= old - 1e-9, "link {k}: {bound} below {old}");
                gap += value - bound;
                gap_face_floor += value - old;
            }
        }
    }
    assert!(
        inside > 100 && outside > 1000,
        "{inside} inside, {outside} outside"
    );
    // Measured with this fit: 2.4 cm against 1.57 m on average (the oscillating weights
    // of a least-squares fit put the smallest face weight far below the field).
    assert!(
        gap < 0.05 * gap_face_floor,
        "mean gaps {} m against {} m",
        gap / outside as f64,
        gap_face_floor / outside as f64
    );
}

#[test]
fn the_counted_search_counts_what_it_evaluates() {
    let (p, _, rdf) = fitted();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    use rand::{Rng, SeedableRng};
    let n = rdf.links().len() as u64;
    let q = ready() + Vector::<ARM_JOINTS>::from_fn(|_, _| rng.random_range(-0.5..0.5));
    let poses = p.forward_kinematics(&q);
    // One point: its sphere bounds in the search, its cell bounds in the search and the
    // final query, its visited links' values in the search and their fields with gradients
    // in the final query, the joints that move its closest link once, every link's sphere
    // centre once, and its run's ball once, with every link's bound over it.
    for x in random_cloud(&mut rng, 20) {
        let (_, r, work) = rdf.cloud_query_counted(p, &poses, &[x]).unwrap();
        let links = visited(rdf, &poses, &x);
        assert_eq!(
            (work.bounds, work.spheres, work.sphere_centres),
            (2 * n, n, n)
        );
        assert_eq!((work.blocks, work.block_bounds), (1, n));
        assert_eq!(work.link_evaluations(), 2 * links.len() as u64);
        for (k, (&e, &v)) in work.evaluations.iter().zip(&work.values).enumerate() {
            let seen = u64::from(links.contains(&k));
            assert_eq!((e, v), (seen, seen), "link {k}");
        }
        let moving = (0..ARM_JOINTS).filter(|&i| p.moves(i, r.link)).count() as u64;
        assert_eq!(work.joints, moving);
        // The arithmetic: a cell bound is a transform and the box distance, a sphere bound
        // 11, a centre a transform, the run's ball 16 and a bound over it 17; an evaluation a
        // transform, the link's field and the gradient's rotation; a value a transform and
        // the field's value.
        let fields: u64 = links
            .iter()
            .map(|&k| {
                let f = &rdf.links()[k].field;
                f.flops(false).arithmetic + f.flops_value().arithmetic
            })
            .sum();
        assert_eq!(
            work.arithmetic,
            2 * n * (33 + 16)
                + n * 11
                + n * 33
                + 16
                + n * 17
                + links.len() as u64 * (33 + 30 + 33)
                + fields
                + 17 * moving
        );
        assert_eq!(work.flops().library_calls, 0);
    }
    // A cloud: the same answer as the plain search; every point's sphere bounds at most once
    // (none in the runs skipped whole); each run's ball at most twice; cell bounds and
    // fields at most for every link of every search (the first point's and the final
    // query's at least).
    let cloud = random_cloud(&mut rng, 300);
    let (k, r, work) = rdf.cloud_query_counted(p, &poses, &cloud).unwrap();
    let (k0, r0) = rdf.cloud_query(p, &poses, &cloud).unwrap();
    assert_eq!((k, r), (k0, r0));
    assert!(work.spheres >= n && work.spheres <= 300 * n, "{work:?}");
    assert!(work.blocks <= 2 * 300_u64.div_ceil(16), "{work:?}");
    assert!(work.block_bounds <= work.blocks * n, "{work:?}");
    assert!(work.bounds >= 2 * n && work.bounds <= 301 * n, "{work:?}");
    assert!(work.link_evaluations() >= 2 && work.link_evaluations() <= work.bounds);
    // An attached object's field is called at most once per search of a point (and the
    // final query: runs of points far from it are skipped whole), and counted apart.
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU64, Ordering};
    /// A field that counts its calls.
    struct Counting {
        inner: fields::Cylinder,
        calls: Arc<AtomicU64>,
    }
    impl fields::DistanceField<3> for Counting {
        fn distance_and_gradient(&self, p: &Vector<3>) -> (f64, Vector<3>) {
            self.calls.fetch_add(1, Ordering::Relaxed);
            self.inner.distance_and_gradient(p)
        }
    }
    impl fields::DistanceFieldHessian<3> for Counting {
        fn distance_gradient_hessian(&self, p: &Vector<3>) -> (f64, Vector<3>, fields::Matrix<3>) {
            self.calls.fetch_add(1, Ordering::Relaxed);
            self.inner.distance_gradient_hessian(p)
        }
    }
    let calls = Arc::new(AtomicU64::new(0));
    let mut with_object = rdf.clone();
    with_object
        .attach(crate::Attached {
            name: "counting ball".into(),
            link: rdf.links()[rdf.links().len() - 1].link,
            link_from_object: crate::Pose::identity(),
            radius: 0.03,
            field: Arc::new(Counting {
                inner: fields::Cylinder::new(0.02, 0.01).unwrap(),
                calls: calls.clone(),
            }),
        })
        .unwrap();
    let (_, _, work) = with_object
        .cloud_query_counted(p, &poses, &cloud[..50])
        .unwrap();
    assert!(work.attached >= 2 && work.attached <= 51, "{work:?}");
    // Beside those, at most once per run's bound (at the run's centre, where the links'
    // bounds do not already keep the run).
    let calls = calls.load(Ordering::Relaxed);
    assert!(
        calls >= work.attached && calls <= work.attached + work.blocks,
        "{calls} calls, {work:?}"
    );
    assert_eq!(work.flops().library_calls, work.attached);
}

#[test]
fn bounded_searches_equal_brute_force() {
    let (p, _, rdf) = fitted();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
    use rand::{Rng, SeedableRng};
    for _ in 0..5 {
        let q = ready() + Vector::<ARM_JOINTS>::from_fn(|_, _| rng.random_range(-0.5..0.5));
        let poses = p.forward_kinematics(&q);
        let cloud = random_cloud(&mut rng, 300);
        let brute = |x: &Point3<f64>| brute_force(rdf, &poses, x);
        for x in &cloud {
            assert_eq!(rdf.query(p, &poses, x).distance, brute(x));
        }
        let (k, r) = rdf.cloud_query(p, &poses, &cloud).unwrap();
        let best = cloud.iter().map(brute).fold(f64::INFINITY, f64::min);
        assert_eq!(r.distance, best);
        assert_eq!(brute(&cloud[k]), best);
    }
    assert!(
        rdf.cloud_query(p, &p.forward_kinematics(&ready()), &[])
            .is_none()
    );
    // The parallel search over blocks: the same exact minimum at the lowest index that
    // attains it, on any number of threads, including with exact ties (a point repeated
    // in several blocks) and a cloud whose blocks do not divide evenly.
    let q = ready() + Vector::<ARM_JOINTS>::from_fn(|_, _| rng.random_range(-0.5..0.5));
    let poses = p.forward_kinematics(&q);
    let mut cloud = random_cloud(&mut rng, 3 * crate::CLOUD_BLOCK + 123);
    let brute = |x: &Point3<f64>| brute_force(rdf, &poses, x);
    let lowest = |c: &[Point3<f64>]| {
        let d: Vec<f64> = c.iter().map(brute).collect();
        let m = d.iter().copied().fold(f64::INFINITY, f64::min);
        (d.iter().position(|&v| v == m).unwrap(), m)
    };
    let (_, seq) = rdf.cloud_query(p, &poses, &cloud).unwrap();
    for ties in [false, true] {
        if ties {
            // The closest point copied into the last block and an earlier one.
            let (k, _) = lowest(&cloud);
            let x = cloud[k];
            let n = cloud.len();
            cloud[n - 1] = x;
            cloud[crate::CLOUD_BLOCK + 5] = x;
        }
        let expected = lowest(&cloud);
        for threads in [1, 2, 3] {
            let (k, r) = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| rdf.cloud_query_par(p, &poses, &cloud))
                .unwrap();
            assert_eq!((k, r.distance), expected, "{threads} threads, ties {ties}");
            assert_eq!(r.distance, seq.distance);
        }
    }
    assert!(rdf.cloud_query_par(p, &poses, &[]).is_none());
    assert!(matches!(
        RobotSdf::from_links(Vec::new()),
        Err(PandaError::Fit(_))
    ));
    // Rebuilding from the fitted links gives the same field (and the same bounds).
    let again = RobotSdf::from_links(rdf.links().to_vec()).unwrap();
    assert_eq!(&again, rdf);
}

#[test]
fn a_grasped_plate_is_part_of_the_robot_with_exact_derivatives() {
    use fields::{Cylinder, DistanceField};
    use std::sync::Arc;
    let (p, _, rdf) = fitted();
    let mut with_plate = rdf.clone();
    let hand = p.link("panda_hand").unwrap();
    // A plate of radius 12 cm, 1 cm thick, held 12 cm in front of the hand frame.
    let plate = Cylinder::new(0.12, 0.005).unwrap();
    let link_from_object = crate::Pose::translation(0.0, 0.0, 0.12);
    with_plate
        .attach(crate::Attached {
            name: "plate".into(),
            link: hand,
            link_from_object,
            radius: 0.121,
            field: Arc::new(plate),
        })
        .unwrap();
    let q = ready();
    let poses = p.forward_kinematics(&q);
    // 2 cm beyond the plate's rim, in the plate's plane.
    let frame = poses.get(hand) * link_from_object;
    let x = frame * Point3::new(0.14, 0.0, 0.0);
    let r = with_plate.query(p, &poses, &x);
    assert_eq!((r.attached, r.link), (Some(0), hand));
    let exact = plate.distance(&frame.inverse_transform_point(&x).coords);
    assert!((r.distance - exact).abs() < 1e-12 && (exact - 0.02).abs() < 1e-12);
    assert!(
        rdf.query(p, &poses, &x).distance > 0.05,
        "without the plate it is farther"
    );
    // Derivatives with the plate closest, against FD (points beyond its far face).
    let h = 1e-6;
    for local in [
        Point3::new(0.05, 0.03, 0.01),
        Point3::new(-0.06, -0.04, 0.012),
    ] {
        let q1 = q + Vector::<ARM_JOINTS>::from_fn(|i, _| 0.02 * i as f64);
        let poses = p.forward_kinematics(&q1);
        let x = (poses.get(hand) * link_from_object) * local;
        let jet = with_plate.query_with_hessian(p, &poses, &x);
        assert_eq!(jet.query.attached, Some(0), "{local}: {:?}", jet.query);
        let mut g_fd = Vector::<ARM_JOINTS>::zeros();
        let mut h_fd = Matrix::<ARM_JOINTS>::zeros();
        for i in 0..ARM_JOINTS {
            let (mut qp, mut qm) = (q1, q1);
            qp[i] += h;
            qm[i] -= h;
            let rp = with_plate.query(p, &p.forward_kinematics(&qp), &x);
            let rm = with_plate.query(p, &p.forward_kinematics(&qm), &x);
            g_fd[i] = (rp.distance - rm.distance) / (2.0 * h);
            h_fd.set_column(i, &((rp.grad_q - rm.grad_q) / (2.0 * h)));
        }
        assert!(
            (jet.query.grad_q - g_fd).norm() < 1e-6,
            "{} vs {g_fd}",
            jet.query.grad_q
        );
        assert!((jet.hess_q - h_fd).norm() < 1e-5 * (1.0 + h_fd.norm()));
    }
}

#[test]
fn an_attached_objects_own_jet_is_its_field_with_the_joint_derivatives_of_its_value() {
    use std::sync::Arc;
    let (p, _, rdf) = fitted();
    let mut held = rdf.clone();
    let link = rdf.links()[rdf.links().len() - 1].link;
    let link_from_object = crate::Pose::from_parts(
        nalgebra::Translation3::new(0.0, 0.0, 0.1),
        nalgebra::UnitQuaternion::from_euler_angles(-std::f64::consts::FRAC_PI_2, 0.0, 0.0),
    );
    // A can: its side is smooth, so the derivatives are checked off its rims.
    let can = fields::Cylinder::new(0.06, 0.08).unwrap();
    held.attach(crate::Attached {
        name: "can".into(),
        link,
        link_from_object,
        radius: 0.1,
        field: Arc::new(can),
    })
    .unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(31);
    use rand::{Rng, SeedableRng};
    let value = |q: &Vector<ARM_JOINTS>, x: &Point3<f64>| {
        let frame = p.forward_kinematics(q).get(link) * link_from_object;
        fields::DistanceField::distance(&can, &frame.inverse_transform_point(x).coords)
    };
    let mut checked = 0;
    while checked < 20 {
        let q = ready() + Vector::<ARM_JOINTS>::from_fn(|_, _| rng.random_range(-0.4..0.4));
        let poses = p.forward_kinematics(&q);
        let frame = poses.get(link) * link_from_object;
        // A point beside the can's side (radially out, within its height).
        let (phi, h, r) = (
            rng.random_range(0.0..std::f64::consts::TAU),
            rng.random_range(-0.05..0.05),
            rng.random_range(0.02..0.12),
        );
        let x = frame.transform_point(&Point3::new(r * phi.cos(), r * phi.sin(), h));
        let jet = held.attached_jet(p, &poses, &x, 0).unwrap();
        // The object's own value, not the minimum with the links.
        assert!((jet.query.distance - value(&q, &x)).abs() < 1e-12);
        assert!((jet.query.distance - (r - 0.06)).abs() < 1e-9);
        let step = 1e-6;
        let mut g_fd = Vector::<ARM_JOINTS>::zeros();
        let mut h_fd = Matrix::<ARM_JOINTS>::zeros();
        for j in 0..ARM_JOINTS {
            let (mut qp, mut qm) = (q, q);
            qp[j] += step;
            qm[j] -= step;
            g_fd[j] = (value(&qp, &x) - value(&qm, &x)) / (2.0 * step);
            let gp = held
                .attached_jet(p, &p.forward_kinematics(&qp), &x, 0)
                .unwrap();
            let gm = held
                .attached_jet(p, &p.forward_kinematics(&qm), &x, 0)
                .unwrap();
            h_fd.set_column(j, &((gp.query.grad_q - gm.query.grad_q) / (2.0 * step)));
        }
        assert!(
            (jet.query.grad_q - g_fd).norm() < 1e-6,
            "{} vs {g_fd}",
            jet.query.grad_q
        );
        let scale = 1.0 + jet.hess_q.norm();
        assert!(
            (jet.hess_q - h_fd).norm() < 1e-5 * scale,
            "{}\nvs\n{h_fd}",
            jet.hess_q
        );
        checked += 1;
    }
    // No such object, or a point that is not finite: nothing.
    let poses = p.forward_kinematics(&ready());
    assert!(
        held.attached_jet(p, &poses, &Point3::new(0.5, 0.0, 0.4), 1)
            .is_none()
    );
    assert!(
        rdf.attached_jet(p, &poses, &Point3::new(0.5, 0.0, 0.4), 0)
            .is_none()
    );
    assert!(
        held.attached_jet(p, &poses, &Point3::new(f64::NAN, 0.0, 0.4), 0)
            .is_none()
    );
}
