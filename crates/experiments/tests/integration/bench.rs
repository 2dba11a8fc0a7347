//! The benchmark runner on the synthetic shape: seeded placements that keep their rules, shards
//! that merge into exactly the single-machine results, resumption without recomputation, the
//! same results on one thread and on two, and the tables.

use std::collections::BTreeMap;

use experiments::bench::{self, Shard};
use fields::{ContractiveSystem, DistanceField, Placed2, Scaled, Vector};
use scenario::avoid::{CanonicalSdf, Method, SdfKind, SolverKind};
use scenario::bench::{
    CLEARANCE, Job, JobResult, PATH_WINDOW, Placement, SIZE_FRACTION, SIZE_SPREAD, TABLE_II,
    TableRow,
};
use scenario::obstacles::{ALL_OBSTACLES, ObstacleKind};

use crate::common::synthetic::{shape, skill};

/// One job on the synthetic shape: GP, Convex, the default gain.
fn job(placement: &Placement, variant: TableRow) -> Job {
    Job {
        shape: "Line".into(),
        placement: *placement,
        variant,
        sdf: SdfKind::Gp,
        solver: SolverKind::Convex,
        s_grad: None,
    }
}

fn jobs(placements: &[Placement]) -> Vec<Job> {
    let mut out = Vec::new();
    for p in placements {
        for v in [TABLE_II[2], TABLE_II[0], TABLE_II[6]] {
            out.push(job(p, v));
        }
    }
    out
}

fn exact_fields() -> BTreeMap<(ObstacleKind, SdfKind), CanonicalSdf> {
    ALL_OBSTACLES
        .iter()
        .map(|&k| ((k, SdfKind::Gp), CanonicalSdf::Exact(k.shape())))
        .collect()
}

#[test]
fn placements_follow_their_rules_and_the_seed() {
    let (shape, skill) = (shape(), skill());
    let ext = 10.0; // the synthetic demonstrations span x from −10 to 0
    for kind in ALL_OBSTACLES {
        let p = scenario::bench::placements(&shape, &skill, kind, 6, 3).unwrap();
        assert_eq!(p.len(), 6);
        assert_eq!(
            p,
            scenario::bench::placements(&shape, &skill, kind, 6, 3).unwrap()
        );
        assert_ne!(
            p,
            scenario::bench::placements(&shape, &skill, kind, 6, 4).unwrap()
        );
        for (k, q) in p.iter().enumerate() {
            assert_eq!((q.index, q.demo, q.obstacle), (k, k % 3 + 1, kind));
            // Stratified along the window: placement k in its own slice of it.
            let w = (PATH_WINDOW[1] - PATH_WINDOW[0]) / 6.0;
            let lo = PATH_WINDOW[0] + w * k as f64;
            assert!((lo..=lo + w).contains(&q.fraction), "{q:?}");
            let s = q.size / (SIZE_FRACTION * ext);
            assert!((SIZE_SPREAD[0]..=SIZE_SPREAD[1]).contains(&s), "{q:?}");
            // Independently: the goal and every start keep the clearance.
            let placed = Placed2::new(
                Scaled {
                    field: kind.shape(),
                    scale: q.size,
                },
                Vector::<2>::from(q.center),
                0.0,
            );
            let goal = skill.attractor();
            assert!(placed.distance(&goal) > CLEARANCE * ext);
            for d in &shape.demos {
                let start = d.trajectory.states().vector::<2>(0).unwrap();
                assert!(placed.distance(&start) > CLEARANCE * ext);
            }
        }
    }
}

#[test]
fn two_circle_scenes_follow_their_rules_and_leave_the_single_placements_alone() {
    let (shape, skill) = (shape(), skill());
    let ext = 10.0;
    let singles = scenario::bench::placements(&shape, &skill, ObstacleKind::Circle, 4, 3).unwrap();
    let p = scenario::bench::two_circle_placements(&shape, &skill, 4, 3).unwrap();
    assert_eq!(
        p,
        scenario::bench::two_circle_placements(&shape, &skill, 4, 3).unwrap()
    );
    assert_ne!(
        p,
        scenario::bench::two_circle_placements(&shape, &skill, 4, 4).unwrap()
    );
    assert_eq!(
        singles,
        scenario::bench::placements(&shape, &skill, ObstacleKind::Circle, 4, 3).unwrap()
    );
    let goal = skill.attractor();
    for (k, q) in p.iter().enumerate() {
        let second = q.second.expect("two circles");
        assert_eq!(
            (q.index, q.demo, q.scene()),
            (k, k % 3 + 1, scenario::bench::TWO_CIRCLES)
        );
        let [w0, _] = scenario::bench::TWO_CIRCLE_WINDOWS;
        let w = (w0[1] - w0[0]) / 4.0;
        let lo = w0[0] + w * k as f64;
        assert!((lo..=lo + w).contains(&q.fraction), "{q:?}");
        // The synthetic paths run along x into the origin: the second circle is nearer the goal.
        assert!(second.center[0] > q.center[0], "{q:?}");
        // Independently: the gap between the circles and every clearance.
        let circles = [(q.center, q.size), (second.center, second.size)]
            .map(|(c, s)| fields::Circle::new(Vector::<2>::from(c), 0.5 * s).unwrap());
        let centres = Vector::<2>::from(q.center) - Vector::<2>::from(second.center);
        assert!(centres.norm() - 0.5 * (q.size + second.size) >= CLEARANCE * ext);
        for c in &circles {
            assert!(c.distance(&goal) > CLEARANCE * ext);
            for d in &shape.demos {
                assert!(
                    c.distance(&d.trajectory.states().vector::<2>(0).unwrap()) > CLEARANCE * ext
                );
            }
        }
        // The job carries both into the scenario; its id names the scene.
        let j = job(q, TABLE_II[0]);
        assert_eq!(j.config().extra, vec![second]);
        assert!(j.id().starts_with("Line-two-circles-"), "{}", j.id());
    }
}

#[test]
fn two_circle_results_have_their_own_table() {
    let (shape, skill) = (shape(), skill());
    let singles = scenario::bench::placements(&shape, &skill, ObstacleKind::Circle, 2, 0).unwrap();
    let two = scenario::bench::two_circle_placements(&shape, &skill, 2, 0).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let one_only = run_into(dir.path(), &jobs(&singles), Shard::ALL);
    let mut all = jobs(&singles);
    all.extend(jobs(&two));
    let results = run_into(dir.path(), &all, Shard::ALL);
    assert_eq!(results.len(), 2 * one_only.len());
    let groups = reports::tables::group_results(&results);
    assert!(groups.iter().any(|g| g.obstacles == 2));
    let md = reports::tables::tables_markdown(&results);
    let (paper_tables, two_table) = md.split_once("## Two circles").expect(&md);
    // The paper's tables are those of the single obstacles alone.
    let single_md = reports::tables::tables_markdown(&one_only);
    let body = |t: &str| t.split_once("\n\n").unwrap().1.to_string();
    assert_eq!(body(paper_tables).trim_end(), body(&single_md).trim_end());
    // The two-circle rows are the means of the two-circle results.
    let sdc = reports::tables::aggregate(
        results
            .iter()
            .filter(|r| r.job.placement.second.is_some() && r.job.variant == TABLE_II[2]),
    )
    .unwrap();
    let row = two_table
        .lines()
        .find(|l| l.starts_with("| SDC_inv | gp | 2 |"))
        .expect(two_table);
    assert!(
        row.contains(&format!(
            "| {:.2} | {:.2} | {:.2} |",
            sdc.vm, sdc.dtwd, sdc.dmin
        )),
        "{row}"
    );
}

fn run_into(dir: &std::path::Path, jobs: &[Job], shard: Shard) -> Vec<JobResult> {
    let (shape, skill) = (shape(), skill());
    bench::run_jobs(&shape, &skill, &exact_fields(), jobs, shard, dir, &|| {}).unwrap()
}

#[test]
fn shards_merge_into_the_single_run_and_runs_resume() {
    let (shape, skill) = (shape(), skill());
    let placements =
        scenario::bench::placements(&shape, &skill, ObstacleKind::Circle, 3, 0).unwrap();
    let jobs = jobs(&placements);
    let whole = tempfile::tempdir().unwrap();
    let all = run_into(whole.path(), &jobs, Shard::ALL);
    assert_eq!(all.len(), 9);
    let merged_dir = tempfile::tempdir().unwrap();
    let first = run_into(merged_dir.path(), &jobs, Shard::parse("1/2").unwrap());
    let second = run_into(merged_dir.path(), &jobs, Shard::parse("2/2").unwrap());
    assert_eq!((first.len(), second.len()), (5, 4));
    let single = bench::collect_results(whole.path()).unwrap();
    let merged = bench::collect_results(merged_dir.path()).unwrap();
    assert_eq!(single, merged);
    assert_eq!(single.len(), 9);
    // The rollouts did something: the obstacles sit on the paths of their demonstrations.
    assert!(
        single
            .iter()
            .all(|r| r.metrics.as_ref().unwrap().dmin_base < 0.0)
    );
    assert!(single.iter().all(|r| r.success()), "{single:?}");
    // Placement 0 of each method and every failure leave a log.
    let logs = std::fs::read_dir(whole.path().join("logs"))
        .unwrap()
        .count();
    assert_eq!(logs, 3);
    // ... and a figure (placement 0 of each method).
    let figures = std::fs::read_dir(whole.path().join("figures"))
        .unwrap()
        .count();
    assert_eq!(figures, 3);
    // A finished job is read back, not recomputed: a marked result file survives a rerun.
    let path = bench::result_path(whole.path(), &jobs[4]);
    let mut marked: JobResult =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    marked.metrics.as_mut().unwrap().rfc = 12345.0;
    std::fs::write(&path, serde_json::to_string(&marked).unwrap()).unwrap();
    // A lost one is recomputed, identically.
    std::fs::remove_file(bench::result_path(whole.path(), &jobs[7])).unwrap();
    let again = run_into(whole.path(), &jobs, Shard::ALL);
    assert_eq!(again[4].metrics.as_ref().unwrap().rfc, 12345.0);
    assert_eq!(again[7], all[7]);
    // A result file of another job under the same name is not trusted.
    let mut wrong = all[2].clone();
    wrong.job.variant = TableRow {
        method: Method::Arpf,
        swept: false,
        support: false,
    };
    std::fs::write(
        bench::result_path(whole.path(), &jobs[2]),
        serde_json::to_string(&wrong).unwrap(),
    )
    .unwrap();
    assert_eq!(run_into(whole.path(), &jobs, Shard::ALL)[2], all[2]);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (shape, skill) = (shape(), skill());
    let placements = scenario::bench::placements(&shape, &skill, ObstacleKind::Box, 2, 1).unwrap();
    let jobs = jobs(&placements);
    let run_with = |threads: usize| {
        let dir = tempfile::tempdir().unwrap();
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run_into(dir.path(), &jobs, Shard::ALL))
    };
    assert_eq!(run_with(1), run_with(2));
}

#[test]
fn tables_put_the_papers_values_beside_ours() {
    let (shape, skill) = (shape(), skill());
    let placements =
        scenario::bench::placements(&shape, &skill, ObstacleKind::Circle, 2, 0).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let results = run_into(dir.path(), &jobs(&placements), Shard::ALL);
    let md = reports::tables::tables_markdown(&results);
    // SDC_inv on GP: our mean VM, then the paper's 0.20.
    let row = md
        .lines()
        .find(|l| l.starts_with("| SDC_inv | gp | 2 |"))
        .expect(&md);
    let vm = reports::tables::aggregate(results.iter().filter(|r| r.job.variant == TABLE_II[2]))
        .unwrap()
        .vm;
    assert!(row.contains(&format!("{vm:.2} (0.20)")), "{row}");
    // Rows without results show the paper's value alone.
    assert!(md.contains("| DT_inv | gp | 0 |"));
    assert!(md.contains("– (0.42)"));
    assert!(!md.contains("## Flow solvers"));
    // No gain sweep: no Table I; no BP or MLP results: no BP or MLP rows.
    assert!(!md.contains("## Table I:"), "{md}");
    assert!(!md.contains("| SDC_inv | bp |") && !md.contains("| SDC_inv | mlp |"));
    // With RK4 jobs the solver table appears.
    let rk4: Vec<Job> = jobs(&placements)
        .into_iter()
        .filter(|j| j.variant == TABLE_II[2])
        .map(|j| Job {
            solver: SolverKind::Rk4,
            ..j
        })
        .collect();
    let mut with_rk4 = results.clone();
    with_rk4.extend(run_into(dir.path(), &rk4, Shard::ALL));
    let md = reports::tables::tables_markdown(&with_rk4);
    assert!(md.contains("## Flow solvers"), "{md}");
    assert!(md.contains("| SDC_inv | rk4 | 2 |"), "{md}");
    assert!(md.contains("| SDC_inv | convex | 2 |"), "{md}");
    let svg = reports::tables::metrics_figure(&results).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("VM [rad]") && svg.contains("SDC sw"));
}

#[test]
fn groups_keep_what_the_tables_need() {
    let (shape, skill) = (shape(), skill());
    let placements =
        scenario::bench::placements(&shape, &skill, ObstacleKind::Circle, 2, 0).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let results = run_into(dir.path(), &jobs(&placements), Shard::ALL);
    let groups = reports::tables::group_results(&results);
    // One group per variant and field: the two placements fall into one group each.
    assert_eq!(groups.len(), jobs(&placements).len() / 2);
    assert!(groups.iter().all(|g| g.sums.count == 2));
    // Means from the groups are the means from the results.
    for v in [TABLE_II[2], TABLE_II[0], TABLE_II[6]] {
        let direct =
            reports::tables::aggregate(results.iter().filter(|r| r.job.variant == v)).unwrap();
        let merged =
            reports::tables::aggregate_groups(groups.iter().filter(|g| g.variant == v)).unwrap();
        assert_eq!(direct.count, merged.count);
        // Collision-free counted independently from the metrics.
        let free = results
            .iter()
            .filter(|r| r.job.variant == v && r.metrics.as_ref().is_some_and(|m| m.collision_free))
            .count();
        assert_eq!(merged.collision_free, free as f64 / merged.count as f64);
        for (a, b) in [
            (direct.vm, merged.vm),
            (direct.dtwd, merged.dtwd),
            (direct.dmin, merged.dmin),
            (direct.mj, merged.mj),
            (direct.success, merged.success),
            (direct.collision_free, merged.collision_free),
            (direct.stuck, merged.stuck),
        ] {
            assert!(
                (a - b).abs() <= 1e-12 * a.abs().max(1.0),
                "{v:?}: {a} vs {b}"
            );
        }
    }
    // A JSON round trip keeps them, and they render the same tables as the results.
    let back: Vec<reports::tables::Group> =
        serde_json::from_str(&serde_json::to_string(&groups).unwrap()).unwrap();
    assert_eq!(back, groups);
    // The rendering does not depend on the order the groups come in (a merged file's order).
    let mut reversed = back.clone();
    reversed.reverse();
    assert_eq!(
        reports::tables::tables_from_groups(&reversed),
        reports::tables::tables_markdown(&results)
    );
    assert!(!reports::tables::tables_markdown(&results).contains("## Per shape"));
    // Over two shapes: twice the rollouts, the same means, a line per shape.
    let mut two = results.clone();
    two.extend(results.iter().cloned().map(|mut r| {
        r.job.shape = "Other".into();
        r
    }));
    let md = reports::tables::tables_markdown(&two);
    assert!(md.contains("over 2 shape(s) (Line, Other)"), "{md}");
    let sdc = |r: &&scenario::bench::JobResult| r.job.variant == TABLE_II[2];
    let a = reports::tables::aggregate(results.iter().filter(sdc)).unwrap();
    let row = md
        .lines()
        .find(|l| l.starts_with("| SDC_inv | gp | 4 |"))
        .expect(&md);
    assert!(row.contains(&format!("{:.2} (0.20)", a.vm)), "{row}");
    assert!(md.contains("## Per shape"), "{md}");
    let line = md
        .lines()
        .find(|l| l.starts_with("| Other | 2 |"))
        .expect(&md);
    assert!(
        line.contains(&format!(
            "{:.0} % ({:.0} %, {:.0} %)",
            100.0 * a.success,
            100.0 * a.collision_free,
            100.0 * a.stuck
        )),
        "{line}"
    );
}

#[test]
fn the_compact_support_rows_cut_the_barrier_and_bend_sdc_less() {
    let (shape, skill) = (shape(), skill());
    let placements =
        scenario::bench::placements(&shape, &skill, ObstacleKind::Circle, 2, 0).unwrap();
    let [sddc_cs, sdc_cs] = scenario::bench::SUPPORT_ROWS;
    assert_eq!(
        (sddc_cs.label(), sdc_cs.label()),
        (
            "SDDC_inv,support".to_string(),
            "SDC_inv,support".to_string()
        )
    );
    let mut all = jobs(&placements);
    for p in &placements {
        all.push(job(p, sdc_cs));
    }
    let cs = all.last().unwrap();
    assert_eq!(cs.config().support, Some(scenario::bench::SUPPORT));
    assert_eq!(all[0].config().support, None);
    let ids: std::collections::BTreeSet<String> = all.iter().map(Job::id).collect();
    assert_eq!(ids.len(), all.len());
    // A job without the field in its JSON (results written before the row existed) reads back
    // as the row without support.
    let text = serde_json::to_string(&all[0]).unwrap();
    assert!(!text.contains("support"));
    let dir = tempfile::tempdir().unwrap();
    let results = run_into(dir.path(), &all, Shard::ALL);
    let mean = |v: TableRow| {
        reports::tables::aggregate(results.iter().filter(|r| r.job.variant == v)).unwrap()
    };
    // Without the support ψ moves the whole plane, and SDC evaluates the skill at ψ(y) along
    // the whole rollout; cut off, the skill is evaluated at y away from the obstacle.
    let (plain, cut) = (mean(TABLE_II[2]), mean(sdc_cs));
    assert!(cut.vm < 0.5 * plain.vm, "VM {} vs {}", cut.vm, plain.vm);
    assert_eq!(cut.success, 1.0);
    let md = reports::tables::tables_markdown(&results);
    let row = md
        .lines()
        .find(|l| l.starts_with("| SDC_inv,support | gp | 2 |"))
        .expect(&md);
    assert!(row.contains(&format!("| {:.2} |", cut.vm)), "{row}");
    assert!(!md.contains("| SDDC_inv,support |"), "{md}");
}

#[test]
fn a_blocked_slice_falls_back_to_the_whole_window_and_a_stalled_skill_is_named() {
    // A fourth demonstration starting on the middle one's path at x = −5: the slice of
    // placement 1 (on that path, 37.5–50 % of its length, x from −6.25 to −5) is blocked.
    let mut shape = shape();
    let mut blocker = shape.demos[1].clone();
    let states: Vec<Vector<2>> = (0..200)
        .map(|k| Vector::<2>::new(-5.0 * (1.0 - k as f64 / 199.0), 0.0))
        .collect();
    blocker.trajectory =
        fields::Trajectory::uniform(0.0, 0.01, fields::Samples::from_vectors(&states).unwrap())
            .unwrap();
    shape.demos.push(blocker);
    let skill = skill();
    let p = scenario::bench::placements(&shape, &skill, ObstacleKind::Circle, 4, 0).unwrap();
    assert_eq!(p[1].demo, 2);
    let slice = PATH_WINDOW[0] + (PATH_WINDOW[1] - PATH_WINDOW[0]) * 0.25;
    assert!(
        !(slice..=slice + 0.125).contains(&p[1].fraction),
        "{:?}",
        p[1]
    );
    assert!((PATH_WINDOW[0]..=PATH_WINDOW[1]).contains(&p[1].fraction));
    let start = Vector::<2>::new(-5.0, 0.0);
    assert!((Vector::<2>::from(p[1].center) - start).norm() > 0.5 * p[1].size + CLEARANCE * 10.0);
    // A skill a thousand times slower stops soon after its start (2 % of the extent): no
    // placement anywhere, and the error says why.
    let norm = ncds::Normalisation {
        goal: vec![0.0, 0.0],
        scale: 10.0,
        time_scale: 0.4,
    };
    let slow = scenario::skill::Skill::Ncds(
        ncds::Ncds::new(&ncds::NcdsWeights::initial(2, &[8, 8], 8, 1e-3, norm, 3).unwrap())
            .unwrap(),
    );
    let err = scenario::bench::placements(
        &crate::common::synthetic::shape(),
        &slow,
        ObstacleKind::Circle,
        2,
        0,
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("paths from the starts are 2–2 % of the extent long"),
        "{err}"
    );
}

#[test]
fn bad_shards_are_errors() {
    for bad in ["0/2", "3/2", "1/0", "a/b", "2"] {
        assert!(Shard::parse(bad).is_err(), "{bad}");
    }
    let s = Shard::parse("2/3").unwrap();
    assert!(s.owns(1) && s.owns(4) && !s.owns(0) && !s.owns(2));
}

#[test]
fn a_scenario_that_cannot_run_is_a_recorded_failure() {
    // The obstacle on the goal: no method can reach it (SDC has no ψ⁻¹(goal)). The run goes
    // on and says why.
    let placement = Placement {
        obstacle: ObstacleKind::Circle,
        index: 0,
        demo: 1,
        fraction: 0.5,
        center: [0.0, 0.0],
        size: 2.0,
        second: None,
    };
    let mut all = jobs(&[placement]);
    let good = scenario::bench::placements(&shape(), &skill(), ObstacleKind::Circle, 1, 0).unwrap();
    all.extend(jobs(&good));
    let dir = tempfile::tempdir().unwrap();
    let results = run_into(dir.path(), &all, Shard::ALL);
    let sdc = &results[0];
    assert_eq!(sdc.job.variant, TABLE_II[2]);
    assert!(sdc.metrics.is_none() && !sdc.success());
    assert!(
        sdc.error.as_deref().unwrap().contains("reaches the goal"),
        "{sdc:?}"
    );
    let a = reports::tables::aggregate(results.iter().filter(|r| r.job.variant == TABLE_II[2]))
        .unwrap();
    assert_eq!((a.count, a.errors), (2, 1));
    assert!(a.success <= 0.5);
    let md = reports::tables::tables_markdown(&results);
    assert!(
        md.contains("| SDC_inv | gp | 2 (1 failed to run) |"),
        "{md}"
    );
}
