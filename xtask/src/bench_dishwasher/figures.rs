//! The study's pictures of the executed paths (Fig. 11 and 17) and its loop timing's stages.

use anyhow::Result;
use experiments::robot_study::{
    self as study, Job, KeptPaths, Method, RobotField, RolloutResult, RolloutSpec, Stage, TaskSetup,
};

use super::{BASE_SPEC, StudyTask};

/// The rollouts of Fig. 11 (or 17) at placement `p`: the skill alone, SDC without and with
/// the held plate's field and SDDC with it, over the task's robot field, each with its name.
pub(super) fn figure_jobs(task: &StudyTask, p: usize) -> Vec<(String, Job)> {
    let bent = RolloutSpec {
        field: task.field,
        // Over the CDF, the study's rollouts take the nearest point first.
        nearest_first: task.field != RobotField::Rdf,
        ..BASE_SPEC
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

/// A rollout's cycle timings as the report's stages.
pub(super) fn loop_timing(id: &str, t: &[study::CycleTiming]) -> reports::robot_study::LoopTiming {
    use reports::robot_study::StageTime;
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
    }
}
