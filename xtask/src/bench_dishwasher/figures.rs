//! The study's pictures of the executed paths (Fig. 11 and 17) and its loop timing's stages.

use anyhow::Result;
use experiments::robot_study::{
    self as study, Job, KeptPaths, Method, RobotField, RolloutResult, RolloutSpec, Stage, TaskSetup,
};

use super::{BASE_SPEC, StudyTask, spec_of};

/// The rollouts of Fig. 11 (or 17) at placement `p`: the skill alone, SDC without and with
/// the held plate's field and SDDC with it, over the task's robot field, each with its name.
pub(super) fn figure_jobs(task: &StudyTask, p: usize) -> Vec<(String, Job)> {
    // The bent rows take their method below; the support is the flow's, as the study's rows.
    let bent = RolloutSpec {
        field: task.field,
        // Over the CDF, the study's rollouts take the nearest point first.
        nearest_first: task.field != RobotField::Rdf,
        ..spec_of(Method::Sdc)
    };
    let (field, object) = match task.field {
        RobotField::Rdf => ("", "the plate's field"),
        RobotField::Cdf => (" over the CDF's sets", "the plate's sets"),
        RobotField::CdfNet => (" over the CDF network", "the plate in it"),
        RobotField::CdfNetLever => (" over the CDF network", "the plate's lever term"),
    };
    let cases = [
        ("the skill alone".to_string(), BASE_SPEC),
        (
            format!("SDC{field}, {object} off"),
            RolloutSpec {
                method: Method::Sdc,
                attached: false,
                ..bent
            },
        ),
        (
            format!("SDC{field}, {object} on"),
            RolloutSpec {
                method: Method::Sdc,
                ..bent
            },
        ),
        (
            format!("SDDC{field}, {object} on"),
            RolloutSpec {
                method: Method::Sddc,
                ..bent
            },
        ),
    ];
    cases
        .into_iter()
        .map(|(name, spec)| {
            let job = Job {
                spec,
                placement: Some(p),
            };
            (name, job)
        })
        .collect()
}

/// Fig. 11 (or 17) in simulation: at placement `p`, the TCP paths of [`figure_jobs`] each
/// beside the first demonstration's, over the kitchen with the stack of cups, from above and
/// from the side. Their results are taken from the run's `results`, their paths from `kept`
/// where the run executed them; any other is rerun.
pub(super) fn paths_figure(
    setup: &TaskSetup<'_, skill_flow::FlowSkill<7>>,
    task: &StudyTask,
    p: &study::Placement,
    results: &[RolloutResult],
    kept: &KeptPaths,
) -> Result<String> {
    let stage = Stage::new(setup.robot, setup.kitchen, setup.script, &[p.body()])?;
    let mut names = Vec::new();
    let mut paths = Vec::new();
    for (name, job) in figure_jobs(task, p.index) {
        let id = job.id(setup.task);
        let (result, path) = match (kept.take(&id), results.iter().find(|r| r.id == id)) {
            (Some(path), Some(result)) => (result.clone(), path),
            _ => {
                let (result, rollout, _) = study::run_job(setup, &job)?;
                let path = rollout.tcp_path(setup.robot.panda)?;
                (result, path)
            }
        };
        names.push(format!(
            "{name}: {} (D_min true {:.0} mm)",
            if result.success { "success" } else { "failure" },
            1e3 * result.d_min_true
        ));
        paths.push(path);
    }
    let panels = path_panels(&names, paths, &stage.posed, &[setup.demo_path]);
    reports::scene_view::demos_svg(
        &format!(
            "{} around {} stacked cups (placement {}): the first demonstration and the executed TCP path",
            setup.script.name, p.levels, p.index
        ),
        &panels,
    )
}

/// One panel per executed path over `posed`: its name, the demonstrations' paths `demos`
/// and the path last.
pub(super) fn path_panels<'a>(
    names: &'a [String],
    paths: Vec<Vec<nalgebra::Point3<f64>>>,
    posed: &'a scene::PosedScene,
    demos: &[&[nalgebra::Point3<f64>]],
) -> Vec<reports::scene_view::DemoPanel<'a>> {
    names
        .iter()
        .zip(paths)
        .map(|(name, path)| {
            let mut all: Vec<Vec<nalgebra::Point3<f64>>> =
                demos.iter().map(|d| d.to_vec()).collect();
            all.push(path);
            reports::scene_view::DemoPanel {
                name,
                posed,
                paths: all,
            }
        })
        .collect()
}

/// A rollout's cycle timings as the report's stages, and each cycle's beside its start.
pub(super) fn loop_timing(id: &str, rollout: &study::Rollout) -> reports::robot_study::LoopTiming {
    use reports::robot_study::{CycleTimes, StageTime};
    let t = &rollout.timings;
    let of = |f: fn(&study::CycleTiming) -> f64| t.iter().map(f).collect::<Vec<f64>>();
    reports::robot_study::LoopTiming {
        rollout: id.to_string(),
        cycles: t.len(),
        max_cloud: t.iter().map(|c| c.cloud_points).max().unwrap_or(0),
        stages: vec![
            StageTime::of("camera frame (212 × 120)", &of(|c| c.frame_ms)),
            StageTime::of("filter and merge", &of(|c| c.filter_merge_ms)),
            StageTime::of(
                "avoidance cloud (and nearest point's tree)",
                &of(|c| c.cloud_ms),
            ),
            StageTime::of("SDC over the period (10 steps)", &of(|c| c.control_ms)),
            StageTime::of("the whole cycle", &of(|c| c.total_ms())),
        ],
        per_cycle: t
            .iter()
            .zip(&rollout.cycles)
            .map(|(c, cycle)| CycleTimes {
                t: cycle.t,
                frame_ms: c.frame_ms,
                filter_merge_ms: c.filter_merge_ms,
                cloud_ms: c.cloud_ms,
                control_ms: c.control_ms,
                cloud_points: c.cloud_points,
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rollout of `n` cycles, cycle `k` at `0.2 k` s taking `k + 1` ms in each stage.
    fn timed(n: usize) -> study::Rollout {
        let cycle = |k: usize| study::Cycle {
            t: 0.2 * k as f64,
            q: [0.0; 7],
            reference: [0.0; 7],
            map_points: 0,
            cloud_points: 100 * k,
            robot_kept: 0,
            gamma: 1.0,
            base_velocity: [0.0; 7],
            velocity: [0.0; 7],
            flags: Vec::new(),
            follow_angle: None,
        };
        let ms = |k: usize| (k + 1) as f64;
        study::Rollout {
            samples: Vec::new(),
            cycles: (0..n).map(cycle).collect(),
            reached: false,
            goal_error_m: 0.0,
            goal_error_rad: 0.0,
            stopped: None,
            timings: (0..n)
                .map(|k| study::CycleTiming {
                    frame_ms: ms(k),
                    filter_merge_ms: ms(k),
                    cloud_ms: ms(k),
                    control_ms: ms(k),
                    cloud_points: 100 * k,
                })
                .collect(),
            followed: None,
        }
    }

    #[test]
    fn the_loop_report_keeps_every_cycle_beside_its_stages() {
        let report = loop_timing("r", &timed(21));
        assert_eq!((report.cycles, report.max_cloud), (21, 2000));
        assert_eq!(report.per_cycle.len(), 21);
        let c = report.per_cycle[7];
        assert_eq!(
            (c.t, c.frame_ms, c.control_ms, c.cloud_points),
            (0.2 * 7.0, 8.0, 8.0, 700)
        );
        // The stages' order statistics: 1..=21 ms, so the median 11, the 95th percentile the
        // 20th value (index round(20 × 0.95) = 19), the largest 21; the whole cycle four times.
        let frame = &report.stages[0];
        assert_eq!(
            (frame.median_ms, frame.p95_ms, frame.max_ms),
            (11.0, 20.0, 21.0)
        );
        let whole = report.stages.last().unwrap();
        assert_eq!((whole.median_ms, whole.max_ms), (44.0, 84.0));
        // The report reads back, and one written before the cycles were kept still reads.
        let json = serde_json::to_string(&report).unwrap();
        let back: reports::robot_study::LoopTiming = serde_json::from_str(&json).unwrap();
        assert_eq!(back, report);
        let mut old: serde_json::Value = serde_json::from_str(&json).unwrap();
        old.as_object_mut().unwrap().remove("per_cycle");
        let old: reports::robot_study::LoopTiming = serde_json::from_value(old).unwrap();
        assert!(old.per_cycle.is_empty());
    }
}
