//! The avoidance scenario end to end on a synthetic shape (straight demonstrations into the
//! origin, an untrained but contractive NCDS), so it runs without LASA: collision freedom by the
//! ground truth, the goal kept or moved as the method says, and the metrics recomputed from the
//! MCAP log.

use fields::{VectorField, fd};
use nalgebra::Vector2;
use scenario::NoClock;
use scenario::avoid::{self, AvoidConfig, CanonicalSdf, Method, SceneFrame, SdfKind, SolverKind};
use scenario::obstacles::ObstacleKind;

use crate::common::synthetic::{shape, skill};

fn config(method: Method, solver: SolverKind) -> AvoidConfig {
    let mut c = AvoidConfig::new(ObstacleKind::Circle, [-5.0, 0.0], 2.0, method);
    c.solver = solver;
    c.flow_steps = 10;
    // Run close to the equilibrium: the tests check where it is.
    c.stop_speed_fraction = 1e-4;
    c
}

fn exact() -> CanonicalSdf {
    avoid::canonical(SdfKind::Gp, ObstacleKind::Circle, None).unwrap()
}

#[test]
fn every_rollout_avoids_the_circle_for_both_methods_and_all_solvers() {
    let (shape, skill, sdf) = (shape(), skill(), exact());
    for method in [Method::Sdc, Method::Sddc] {
        for solver in [SolverKind::Convex, SolverKind::Euler, SolverKind::Rk4] {
            let mut c = config(method, solver);
            c.support = Some([1.0, 3.0]);
            let (r, log) = avoid::run(&shape, &skill, &sdf, &c, &NoClock).unwrap();
            let tag = format!("{method:?} {solver:?}");
            assert_eq!(r.frame.scale, 1.0, "extent 10 = scene extent");
            assert!(r.all_collision_free, "{tag}: {:?}", r.pairs);
            assert!(r.all_reached_goal, "{tag}: {:?}", r.pairs);
            // The middle demonstration runs deep through the obstacle without the method.
            assert!(
                r.pairs[1].dmin_base < -0.5,
                "{tag}: {}",
                r.pairs[1].dmin_base
            );
            // Cut-off barrier: the goal is kept exactly (up to the convergence tolerance).
            assert!(
                r.max_final_offset_rel < 1e-3,
                "{tag}: {}",
                r.max_final_offset_rel
            );
            // The safety distance holds by the ground truth: at least t_save minus one step.
            for p in &r.pairs {
                assert!(
                    p.dmin > 0.1 - 0.05,
                    "{tag}: demo {} D_min {}",
                    p.demo,
                    p.dmin
                );
            }
            assert_eq!(log.rollouts.len(), 3);
        }
    }
}

#[test]
fn sdc_without_compact_support_moves_the_equilibrium_by_the_predicted_offset() {
    let (shape, skill, sdf) = (shape(), skill(), exact());
    let (r, log) = avoid::run(
        &shape,
        &skill,
        &sdf,
        &config(Method::Sdc, SolverKind::Convex),
        &NoClock,
    )
    .unwrap();
    // Fixed point ψ(y*) = goal: y* = s/(Γ(y*) − t) along +x, Γ(y*) = 4 + |y*|: |y*| = 0.02547.
    let y = (0.1f64 / 3.9 + 0.1 / (3.9 + 0.0256)) / 2.0;
    for rollout in &log.rollouts {
        let q = &rollout.modulated.last().unwrap().q;
        assert!(
            (q[0] - y).abs() < 2e-3 && q[1].abs() < 2e-3,
            "end {q:?}, expected ({y}, 0)"
        );
    }
    // The report's equilibrium is ψ⁻¹(goal), where every rollout converged.
    assert!(
        (r.equilibrium[0] - y).abs() < 1e-4 && r.equilibrium[1].abs() < 1e-6,
        "{:?}",
        r.equilibrium
    );
    assert!((r.equilibrium_offset_rel - y / 10.0).abs() < 1e-5);
    assert!(r.pairs.iter().all(|p| p.converged && !p.stalled));
    // The log's outline of the obstacle (a circle of radius 0.5 · size = 1 at (−5, 0), traced on
    // a 201² grid over ±size: 0.02 apart) lies on the circle, all the way round.
    let [outline] = &log.outlines[..] else {
        panic!("one outline expected, got {}", log.outlines.len())
    };
    assert!(outline.points.len() > 100);
    for p in &outline.points {
        let r = ((p[0] + 5.0).powi(2) + p[1].powi(2)).sqrt();
        assert!((r - 1.0).abs() < 1e-3, "outline point {p:?} at radius {r}");
    }
    let turn: f64 = outline
        .points
        .iter()
        .zip(outline.points.iter().cycle().skip(1))
        .map(|(a, b)| (b[1] + 0.0).atan2(b[0] + 5.0) - (a[1]).atan2(a[0] + 5.0))
        .map(|d| {
            (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
        })
        .sum();
    assert!(
        (turn.abs() - std::f64::consts::TAU).abs() < 1e-6,
        "winds {turn}"
    );
    // SDDC keeps the goal with the same barrier.
    let (r2, _) = avoid::run(
        &shape,
        &skill,
        &sdf,
        &config(Method::Sddc, SolverKind::Convex),
        &NoClock,
    )
    .unwrap();
    assert!(
        r2.max_final_offset_rel < 1e-3,
        "{}",
        r2.max_final_offset_rel
    );
    assert!(r.max_final_offset_rel > 2e-3);
}

#[test]
fn the_swept_barrier_avoids_the_obstacle_and_bends_less() {
    let (shape, skill, sdf) = (shape(), skill(), exact());
    let mut c = config(Method::Sdc, SolverKind::Convex);
    c.support = Some([1.0, 3.0]);
    let (plain, _) = avoid::run(&shape, &skill, &sdf, &c, &NoClock).unwrap();
    c.swept = true;
    let (swept, log) = avoid::run(&shape, &skill, &sdf, &c, &NoClock).unwrap();
    assert!(
        swept.all_collision_free && swept.all_reached_goal,
        "{:?}",
        swept.pairs
    );
    assert_eq!(log.scenario["swept"], "true");
    // Behind the obstacle the skill heads away from it: the swept factor leaves it alone, so
    // the rollouts deviate less from the skill overall.
    let dtwd = |r: &avoid::AvoidReport| r.pairs.iter().map(|p| p.dtwd).sum::<f64>();
    assert!(
        dtwd(&swept) < dtwd(&plain),
        "{} vs {}",
        dtwd(&swept),
        dtwd(&plain)
    );
}

#[test]
fn the_metrics_can_be_recomputed_from_the_mcap_log() {
    let (shape, skill, sdf) = (shape(), skill(), exact());
    let c = config(Method::Sddc, SolverKind::Rk4);
    let (r, log) = avoid::run(&shape, &skill, &sdf, &c, &NoClock).unwrap();
    let back = formats::mcap_log::decode(&formats::mcap_log::encode(&log).unwrap()).unwrap();
    assert_eq!(back.scenario["method"], "sddc");
    assert_eq!(back.scenario["obstacle_center"], "[-5.0,0.0]");
    // docs/mcap.md's keys that only the run knows: the control period and the skill.
    assert_eq!(back.scenario["dt"], "0.01");
    assert_eq!(back.scenario["skill"], "ncds");
    for (p, rollout) in r.pairs.iter().zip(&back.rollouts) {
        let again = avoid::pair_metrics(
            p.demo,
            &rollout.base,
            &rollout.modulated,
            &avoid::RunOutcome {
                converged: p.converged,
                stalled: p.stalled,
                evaluations: 0,
                max_condition: p.max_condition,
            },
            &Vector2::zeros(),
            &r.extent,
            &c,
        )
        .unwrap();
        assert_eq!((again.dtwd, again.rfc, again.mj), (p.dtwd, p.rfc, p.mj));
        // Independently: D_min as the smallest logged true distance, which is the distance of
        // the logged state to the circle; VM as the mean atan2 angle between fc and fm.
        let dmin = rollout
            .modulated
            .iter()
            .map(|s| ((s.q[0] + 5.0).hypot(s.q[1]) - 1.0, s.gamma_true.unwrap()))
            .inspect(|(a, b)| assert!((a - b).abs() < 1e-12))
            .map(|(a, _)| a)
            .fold(f64::INFINITY, f64::min);
        assert!((dmin - p.dmin).abs() < 1e-12);
        let vm = rollout
            .modulated
            .iter()
            .map(|s| {
                let cross = s.fc[0] * s.fm[1] - s.fc[1] * s.fm[0];
                let dot = s.fc[0] * s.fm[0] + s.fc[1] * s.fm[1];
                cross.atan2(dot).abs()
            })
            .sum::<f64>()
            / rollout.modulated.len() as f64;
        assert!((vm - p.vm).abs() < 1e-9, "{vm} vs {}", p.vm);
        // The base topic is the skill alone: fm = fc, and fc is the skill at q.
        for s in &rollout.base {
            assert_eq!(s.fc, s.fm);
            let v = skill.velocity(&Vector2::new(s.q[0], s.q[1])).unwrap();
            assert!((v - Vector2::new(s.fc[0], s.fc[1])).norm() < 1e-9);
        }
    }
}

#[test]
fn the_scene_frame_and_the_skill_in_it_are_consistent() {
    let shape = shape();
    let ext = scenario::skill::extent(&shape);
    let goal = Vector2::new(0.5, -0.25);
    let frame = SceneFrame::new(&goal, &ext);
    let x = Vector2::new(-3.0, 0.7);
    assert!((frame.to_data(&frame.to_scene(&x)) - x).norm() < 1e-12);
    assert!((frame.scale - ext.size / avoid::SCENE_EXTENT).abs() < 1e-15);
    let skill = skill();
    let s = avoid::InScene {
        skill: &skill,
        frame: SceneFrame {
            origin: [0.5, -0.25],
            scale: 2.5,
        },
    };
    let z = Vector2::new(-1.0, 0.3);
    let j = s.jacobian(&z).unwrap();
    let j_fd = fd::jacobian(|p| s.velocity(p).unwrap(), &z, 1e-6);
    assert!((j - j_fd).norm() < 1e-6 * (1.0 + j.norm()), "{j} vs {j_fd}");
}

#[test]
fn bad_scenarios_are_errors() {
    let (shape, skill, sdf) = (shape(), skill(), exact());
    let mut c = config(Method::Sdc, SolverKind::Convex);
    c.size = 0.0;
    assert!(avoid::run(&shape, &skill, &sdf, &c, &NoClock).is_err());
    let mut c = config(Method::Sdc, SolverKind::Convex);
    c.support = Some([0.05, 2.0]);
    let err = avoid::run(&shape, &skill, &sdf, &c, &NoClock).unwrap_err();
    assert!(format!("{err}").contains("support"), "{err}");
    assert!(avoid::canonical(SdfKind::Bp, ObstacleKind::Arc, None).is_err());
    for (bad, needle) in [
        (
            AvoidConfig {
                friction: Some(0.0),
                ..config(Method::Sdc, SolverKind::Convex)
            },
            "friction",
        ),
        (
            AvoidConfig {
                flow_steps: 0,
                ..config(Method::Sdc, SolverKind::Euler)
            },
            "step",
        ),
        (
            AvoidConfig {
                center: [f64::NAN, 0.0],
                ..config(Method::Sdc, SolverKind::Convex)
            },
            "centre",
        ),
        (
            AvoidConfig {
                goal_tolerance: 0.0,
                ..config(Method::Sdc, SolverKind::Convex)
            },
            "tolerance",
        ),
        (
            AvoidConfig {
                extra: vec![avoid::ObstacleAt {
                    center: [0.0, f64::INFINITY],
                    size: 1.0,
                }],
                ..config(Method::Sdc, SolverKind::Convex)
            },
            "centre",
        ),
        (
            AvoidConfig {
                extra: vec![avoid::ObstacleAt {
                    center: [0.0, 3.0],
                    size: -1.0,
                }],
                ..config(Method::Mm, SolverKind::Convex)
            },
            "size",
        ),
        (
            AvoidConfig {
                extra: vec![
                    avoid::ObstacleAt {
                        center: [0.0, 3.0],
                        size: 1.0,
                    };
                    baselines::MAX_OBSTACLES
                ],
                ..config(Method::Mm, SolverKind::Convex)
            },
            "at most",
        ),
        (
            AvoidConfig {
                only_demo: Some(0),
                ..config(Method::Sdc, SolverKind::Convex)
            },
            "numbered from 1",
        ),
        (
            AvoidConfig {
                speed_limit_factor: Some(0.0),
                ..config(Method::Sdc, SolverKind::Convex)
            },
            "speed limit",
        ),
    ] {
        let err = bad.validate().unwrap_err();
        assert!(format!("{err}").contains(needle), "{err}");
    }
    // A demonstration the shape does not have (it has 3).
    let c = AvoidConfig {
        only_demo: Some(4),
        ..config(Method::Sdc, SolverKind::Convex)
    };
    let err = avoid::run(&shape, &skill, &sdf, &c, &NoClock).unwrap_err();
    assert!(
        format!("{err}").contains("3 demonstrations, not 4"),
        "{err}"
    );
    // One demonstration only: one rollout, numbered 0 in the log, from that start.
    let c = AvoidConfig {
        only_demo: Some(3),
        ..config(Method::Sdc, SolverKind::Convex)
    };
    let (r, log) = avoid::run(&shape, &skill, &sdf, &c, &NoClock).unwrap();
    assert_eq!((r.pairs.len(), r.pairs[0].demo), (1, 3));
    assert_eq!(log.rollouts.len(), 1);
    assert_eq!(log.rollouts[0].modulated[0].q, vec![-10.0, -1.0]);
    assert_eq!(log.scenario["only_demo"], "3");
    let d = &shape.demos[1].trajectory;
    let mid = avoid::point_along(d, 0.5).unwrap();
    assert!(
        (mid[0] + 5.0).abs() < 1e-9 && mid[1].abs() < 1e-12,
        "{mid:?}"
    );
}

#[test]
fn the_baselines_run_through_the_same_scenario() {
    let (shape, skill, sdf) = (shape(), skill(), exact());
    for method in [Method::Mm, Method::Dt, Method::Arpf] {
        let (r, log) = avoid::run(
            &shape,
            &skill,
            &sdf,
            &config(method, SolverKind::Convex),
            &NoClock,
        )
        .unwrap();
        let name = serde_json::to_value(method).unwrap();
        assert_eq!(log.scenario["method"], name.as_str().unwrap());
        assert_eq!(r.pairs.len(), 3);
        for p in &r.pairs {
            assert!(
                p.dmin.is_finite() && p.vm.is_finite() && p.steps > 10,
                "{method:?}"
            );
        }
        match method {
            // MM's normal eigenvalue vanishes on the surface: it never enters.
            Method::Mm => {
                assert!(r.all_collision_free && r.all_reached_goal, "{:?}", r.pairs);
                assert_eq!(r.equilibrium, [0.0, 0.0]);
            }
            // DT moves its equilibrium like SDC (ψ⁻¹(goal)).
            Method::Dt => {
                assert!(r.all_collision_free, "{:?}", r.pairs);
                assert!(
                    (r.equilibrium_offset_rel - 0.00255).abs() < 2e-4,
                    "{}",
                    r.equilibrium_offset_rel
                );
            }
            _ => {}
        }
    }
}

#[test]
fn dt_on_the_hilbert_map_avoids_the_circle() {
    // The original DT setting: the flow driven by the Hilbert map's margin 1 − 2p. The map is
    // not a distance, so collisions are judged by the exact circle as always.
    let (shape, skill) = (shape(), skill());
    let hm = avoid::canonical(SdfKind::Hm, ObstacleKind::Circle, None).unwrap();
    assert!(matches!(hm, CanonicalSdf::Occupancy(_)));
    let mut cfg = config(Method::Dt, SolverKind::Convex);
    cfg.sdf = SdfKind::Hm;
    let (r, log) = avoid::run(&shape, &skill, &hm, &cfg, &NoClock).unwrap();
    assert_eq!(log.scenario["sdf"], "hm");
    assert!(r.all_collision_free, "{:?}", r.pairs);
    assert!(r.all_reached_goal, "{:?}", r.pairs);
    // The margin's gradient decays away from the obstacle: the equilibrium hardly moves.
    assert!(
        r.equilibrium_offset_rel < 1e-4,
        "{}",
        r.equilibrium_offset_rel
    );
}

#[test]
fn the_contraction_audit_shows_what_each_method_keeps() {
    use scenario::method_audit::{AuditConfig, audit};
    let (shape, skill, sdf) = (shape(), skill(), exact());
    let cfg = AuditConfig {
        grid: 16,
        ..AuditConfig::default()
    };
    let run = |method| {
        audit(
            &shape,
            &skill,
            &sdf,
            &config(method, SolverKind::Convex),
            &cfg,
        )
        .unwrap()
    };
    // The skill contracts everywhere on the grid (an untrained NCDS is nearly −c·x).
    let sdc = run(Method::Sdc);
    assert_eq!(sdc.points, 256);
    assert_eq!(sdc.skill_non_negative, 0.0);
    // SDC is a coordinate change: in the metric J_ψᵀJ_ψ its generalised Jacobian is the
    // skill's at ψ(y), to finite-difference accuracy, and its executed pairs approach
    // monotonically in ψ-coordinates as the skill's do...
    let own = sdc.own_metric.unwrap();
    assert!(
        own.broken == 0.0 && own.max_abs_difference < 1e-3,
        "{sdc:?}"
    );
    assert!(
        sdc.pairs_own_metric.unwrap().growth_max <= 1.0 + 1e-9,
        "{sdc:?}"
    );
    assert_eq!(sdc.skill_pairs.growth_max, 1.0);
    // ... while in the identity metric it does not contract everywhere near the obstacle.
    assert!(sdc.identity.broken > 0.05, "{sdc:?}");
    // DT as printed (36) loses contraction in its own metric on part of the grid.
    let dt = run(Method::Dt);
    assert!(dt.own_metric.unwrap().broken > 0.05, "{dt:?}");
    // MM has no metric of its own; in the identity metric it breaks the skill's contraction.
    let mm = run(Method::Mm);
    assert!(
        mm.own_metric.is_none() && mm.identity.broken > 0.1,
        "{mm:?}"
    );
    // ARPF's case: on the line of symmetry the start heads at the circle's centre, the
    // rollout stops at the safety distance while its neighbour slides past: the pair separates.
    let arpf = run(Method::Arpf);
    assert!(arpf.pairs.growth_max > 10.0, "{arpf:?}");
    assert!(
        arpf.pairs.growth_max > 5.0 * sdc.pairs.growth_max,
        "{arpf:?}"
    );
}

#[test]
fn two_circles_are_avoided_and_logged_as_their_union() {
    let (shape, skill, sdf) = (shape(), skill(), exact());
    // Two circles on the middle demonstration's straight path (y = 0), a passage between.
    let first = ([-7.0, 0.2], 1.6);
    let second = avoid::ObstacleAt {
        center: [-3.0, -0.2],
        size: 1.6,
    };
    let circles = [
        fields::Circle::new(Vector2::new(-7.0, 0.2), 0.8).unwrap(),
        fields::Circle::new(Vector2::new(-3.0, -0.2), 0.8).unwrap(),
    ];
    for method in [Method::Sddc, Method::Sdc, Method::Mm] {
        let mut c = AvoidConfig::new(ObstacleKind::Circle, first.0, first.1, method);
        c.extra.push(second);
        c.support = Some([1.0, 3.0]);
        let (r, log) = avoid::run(&shape, &skill, &sdf, &c, &NoClock).unwrap();
        assert!(r.all_collision_free, "{method:?}: {:?}", r.pairs);
        assert!(r.all_reached_goal, "{method:?}: {:?}", r.pairs);
        // The middle rollout passes both: the ground truth logged is the distance to the
        // nearer circle, recomputed here from the two circles.
        let middle = &log.rollouts[1].modulated;
        let (mut near_first, mut near_second) = (false, false);
        for s in middle {
            let q = Vector2::new(s.q[0], s.q[1]);
            let d = [0, 1].map(|k| fields::DistanceField::distance(&circles[k], &q));
            assert!((s.gamma_true.unwrap() - d[0].min(d[1])).abs() < 1e-12);
            near_first |= d[0] < 0.5;
            near_second |= d[1] < 0.5;
        }
        assert!(near_first && near_second, "{method:?} did not pass both");
        // The scenario record names the second obstacle.
        assert!(
            log.scenario["extra_obstacles"].contains("-3.0"),
            "{:?}",
            log.scenario
        );
    }
}

#[test]
fn a_far_second_obstacle_changes_nothing_for_the_flow_and_little_for_mm() {
    let (shape, skill, sdf) = (shape(), skill(), exact());
    for method in [Method::Sddc, Method::Mm] {
        let one = config(method, SolverKind::Convex);
        let mut two = one.clone();
        two.extra.push(avoid::ObstacleAt {
            center: [500.0, 500.0],
            size: 2.0,
        });
        let (a, _) = avoid::run(&shape, &skill, &sdf, &one, &NoClock).unwrap();
        let (b, _) = avoid::run(&shape, &skill, &sdf, &two, &NoClock).unwrap();
        for (p, q) in a.pairs.iter().zip(&b.pairs) {
            match method {
                // The union's minimum is the near circle's value, bit for bit.
                Method::Sddc => assert_eq!((p.dmin, p.vm, p.dtwd), (q.dmin, q.vm, q.dtwd)),
                // MM weighs the two modulations: the far one's weight is ≈ 0, not 0.
                _ => {
                    assert!((p.dmin - q.dmin).abs() < 1e-3, "{} vs {}", p.dmin, q.dmin);
                    assert!((p.vm - q.vm).abs() < 1e-3, "{} vs {}", p.vm, q.vm);
                }
            }
        }
    }
}

#[test]
fn shared_skill_rollouts_give_the_same_scenario_and_are_ignored_when_they_do_not_fit() {
    let (shape, skill, sdf) = (shape(), skill(), exact());
    let c = config(Method::Sdc, SolverKind::Convex);
    let shared = avoid::SkillRollouts::new(&shape, &skill, &c).unwrap();
    let (alone, alone_log) = avoid::run(&shape, &skill, &sdf, &c, &NoClock).unwrap();
    let (with, with_log) =
        avoid::run_with(&shape, &skill, &sdf, &c, Some(&shared), &NoClock).unwrap();
    assert_eq!(alone.pairs, with.pairs);
    assert_eq!(alone_log, with_log);
    // The base rollouts in the log are the shared paths, step for step.
    for (i, r) in with_log.rollouts.iter().enumerate() {
        let path = shared.path(i).unwrap();
        assert_eq!(r.base.len(), path.len());
        let last = r.base.last().unwrap();
        let z = path.last().unwrap().0;
        let x = with.frame.to_data(&z);
        assert_eq!(last.q, vec![x.x, x.y]);
    }
    // Rollouts made with another horizon do not fit: the scenario integrates its own.
    let mut short = c.clone();
    short.horizon_factor *= 0.25;
    let shared_short = avoid::SkillRollouts::new(&shape, &skill, &short).unwrap();
    assert!(shared_short.path(0).unwrap().len() < shared.path(0).unwrap().len());
    let (other, _) =
        avoid::run_with(&shape, &skill, &sdf, &c, Some(&shared_short), &NoClock).unwrap();
    assert_eq!(other.pairs, alone.pairs);
    // Rollouts with the same horizon and stop rule from other starts (the demonstrations
    // shifted sideways: same extent, speed and length) do not fit either.
    let mut shifted = shape.clone();
    for d in &mut shifted.demos {
        let moved: Vec<_> = (0..d.trajectory.states().len())
            .map(|k| d.trajectory.states().vector::<2>(k).unwrap() + Vector2::new(0.0, 0.5))
            .collect();
        d.trajectory = fields::Trajectory::new(
            d.trajectory.times().to_vec(),
            fields::Samples::from_vectors(&moved).unwrap(),
        )
        .unwrap();
    }
    let elsewhere = avoid::SkillRollouts::new(&shifted, &skill, &c).unwrap();
    assert_ne!(
        elsewhere.path(0).unwrap()[0].0,
        shared.path(0).unwrap()[0].0
    );
    let (other, _) = avoid::run_with(&shape, &skill, &sdf, &c, Some(&elsewhere), &NoClock).unwrap();
    assert_eq!(other.pairs, alone.pairs);
}
