//! The study's plan: identifiers, `--quick` within the full plan, the figures' jobs among the run's.

use super::*;

/// The plan as documented (decision 0023): every rollout's id is its own (a shared id
/// would overwrite another's result file), `--quick` runs a part of the full plan, and a
/// placement has 24 rollouts on PLACE PLATE, 29 on PLACE PLATE IN RACK and 7 chains of each kind
/// (9 more at every stack, 13 at the first).
#[test]
fn every_planned_rollout_has_its_own_id_and_quick_is_part_of_the_full_plan() {
    let plan = |ablations: bool| {
        let mut ids = Vec::new();
        for placement in [None, Some(0), Some(39)] {
            for task in &TASKS {
                ids.extend(
                    jobs_of(task, placement, ablations)
                        .iter()
                        .map(|j| j.id(task.name)),
                );
            }
            if ablations {
                ids.extend(
                    ncds::ncds_jobs(placement)
                        .iter()
                        .map(|j| j.id(ncds::NCDS_TASK)),
                );
            }
            for name in [chain::CHAIN, opening::OPENING] {
                ids.extend(
                    chain::chain_jobs(placement, ablations)
                        .iter()
                        .map(|j| j.id(name)),
                );
                if ablations {
                    ids.extend(
                        chain::chain_ablation_jobs(placement, true)
                            .iter()
                            .map(|j| j.id(name)),
                    );
                }
            }
        }
        ids
    };
    let full = plan(true);
    let unique: std::collections::BTreeSet<&String> = full.iter().collect();
    assert_eq!(unique.len(), full.len(), "{full:?}");
    let quick = plan(false);
    assert!(quick.iter().all(|id| unique.contains(id)), "{quick:?}");
    assert_eq!(jobs_of(&TASKS[0], Some(0), true).len(), 24);
    assert_eq!(jobs_of(&TASKS[1], Some(0), true).len(), 29);
    // The flow's rows take the support but for the ablation of it: one row a method.
    let bare = |jobs: Vec<Job>| {
        jobs.iter()
            .filter(|j| matches!(j.spec.method, Method::Sdc | Method::Sddc) && !j.spec.support)
            .count()
    };
    assert_eq!(bare(jobs_of(&TASKS[0], Some(0), true)), 2);
    assert_eq!(bare(jobs_of(&TASKS[1], Some(0), true)), 2);
    assert_eq!(bare(jobs_of(&TASKS[0], Some(0), false)), 0);

    assert_eq!(chain::chain_jobs(Some(0), true).len(), 7);
    assert_eq!(chain::chain_ablation_jobs(Some(0), true).len(), 13);
    // Without the solvers' four rows, the rest at every stack.
    let rest = chain::chain_ablation_jobs(Some(0), false);
    assert_eq!(rest.len(), 9);
    assert!(rest.iter().all(|j| j.job.spec.solver == Solver::Convex));
    assert_eq!(quick.len(), 3 * (5 + 5 + 3 + 3));
    // The figures' rollouts and chains are among those the run executes, in either mode,
    // so a figure is drawn from kept paths and reruns nothing the run did not reload.
    for (ablations, ids) in [(false, &quick), (true, &full)] {
        for task in &TASKS {
            for (_, job) in figures::figure_jobs(task, 0) {
                assert!(ids.contains(&job.id(task.name)), "{}", job.id(task.name));
            }
        }
        for name in [chain::CHAIN, opening::OPENING] {
            for job in chain::figure_jobs(0, ablations) {
                assert!(ids.contains(&job.id(name)), "{}", job.id(name));
            }
        }
    }
}

/// The support's rule as the committed results' ids have it: SDC and SDDC with it, the skill
/// and the baselines without (`spec_of`), so the results of a run reload by their ids.
#[test]
fn the_flow_takes_the_support_and_the_ids_say_so() {
    let id = |method| {
        Job {
            spec: spec_of(method),
            placement: Some(0),
        }
        .id("place-plate")
    };
    assert_eq!(
        id(Method::Sdc),
        "place-plate-sdc-convex-support-every-held-impedance-p00"
    );
    assert_eq!(
        id(Method::Sddc),
        "place-plate-sddc-convex-support-every-held-impedance-p00"
    );
    assert_eq!(
        id(Method::Skill),
        "place-plate-skill-convex-every-held-impedance-p00"
    );
    for method in [Method::Mm, Method::Arpf, Method::Dt] {
        assert!(!spec_of(method).support, "{method:?}");
        assert!(!id(method).contains("support"), "{}", id(method));
    }
    // The tapered fallback is a row of its own; every committed id is without it.
    let tapered = Job {
        spec: RolloutSpec {
            tapered_fallback: true,
            ..spec_of(Method::Sdc)
        },
        placement: Some(0),
    };
    assert_eq!(
        tapered.id("place-plate"),
        "place-plate-sdc-convex-support-tapered-every-held-impedance-p00"
    );
    for method in [Method::Skill, Method::Sdc, Method::Sddc, Method::Mm] {
        assert!(!spec_of(method).tapered_fallback, "{method:?}");
    }
}
