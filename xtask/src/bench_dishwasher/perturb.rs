//! The perturbations of Fig. 12 and 15: a pushed rollout against its unpushed twin.

use std::path::Path;

use anyhow::Result;
use experiments::robot_study::{self as study, Method, Robot, Stage, Task};

use super::{load_skill, spec_of};

/// The pushes of Fig. 12 (PLACE PLATE IN RACK: 0.3 rad of joint 7, then 5 cm of the TCP
/// sideways) and Fig. 15 (MOVE SINE: the TCP push alone), at the paper's moments scaled to the
/// demonstration's duration `duration` (10 s and 21 s of a 30 s task).
pub fn pushes_of(skill: &str, duration: f64) -> Vec<study::Push> {
    let joint = study::Push {
        at: duration * 10.0 / 30.0,
        kind: study::PushKind::Joint { joint: 6, rad: 0.3 },
    };
    let tcp = |at| study::Push {
        at,
        kind: study::PushKind::Tcp {
            offset: [0.0, 0.05, 0.0],
        },
    };
    if skill == "move-sine" {
        vec![tcp(duration * 0.4)]
    } else {
        vec![joint, tcp(duration * 21.0 / 30.0)]
    }
}

/// The perturbation study: per skill and method (the skill alone, SDC with the object's
/// field) in the kitchen without cups, the pushed rollout against the unpushed one; writes
/// `figures/perturb-<skill>-<method>.svg` and returns the reports.
pub(super) fn perturbations(
    robot: &Robot,
    kitchen: &scene::Scene,
    root: &Path,
    cache: &Path,
    seed: u64,
    out: &Path,
) -> Result<Vec<reports::robot_study::PerturbationReport>> {
    let mut reports_out = Vec::new();
    for name in ["place-plate-in-rack", "move-sine"] {
        let loaded = load_skill(name, robot.panda, robot.hulls, kitchen, root, cache, seed)?;
        let duration = loaded.demos.demos[0].times.last().copied().unwrap_or(10.0);
        let stage = Stage::new(robot, kitchen, &loaded.demos.script, &[])?;
        let camera = study::camera(robot.panda, seed)?;
        let view = camera.self_view(robot.panda, &stage.hulls)?;
        let pushes = pushes_of(name, duration);
        for method in [Method::Skill, Method::Sdc] {
            let spec = spec_of(method);
            let run = |task: &Task| {
                study::run(
                    robot,
                    &stage,
                    &camera,
                    &view,
                    &loaded.skill,
                    task,
                    &spec,
                    &mut |_| {},
                )
            };
            let calm = run(&loaded.task)?;
            let pushed_task = Task {
                pushes: pushes.clone(),
                ..loaded.task.clone()
            };
            let pushed = run(&pushed_task)?;
            let (series, recoveries) = study::compare(robot.panda, &calm, &pushed, &pushes)?;
            let every = |f: fn(&study::SeriesPoint) -> f64| -> Vec<(f64, f64)> {
                series.iter().step_by(2).map(|p| (p.t, f(p))).collect()
            };
            let svg = reports::plot::lines_svg(
                "t (s)",
                &[
                    reports::plot::LinePanel {
                        title: format!(
                            "{}, {}: distance to the unpushed rollout",
                            loaded.demos.script.name,
                            method.name()
                        ),
                        y_label: "distance".into(),
                        log: true,
                        series: vec![
                            ("joints (rad)".into(), every(|p| p.joint_distance)),
                            ("TCP (m)".into(), every(|p| p.tcp_distance)),
                        ],
                    },
                    reports::plot::LinePanel {
                        title: "the pushed rollout's TCP speed".into(),
                        y_label: "speed".into(),
                        log: false,
                        series: vec![
                            ("linear (m/s)".into(), every(|p| p.tcp_speed)),
                            ("angular (rad/s)".into(), every(|p| p.angular_speed)),
                        ],
                    },
                ],
                &pushes.iter().map(|p| p.at).collect::<Vec<_>>(),
            )?;
            let path = out
                .join("figures")
                .join(format!("perturb-{name}-{}.svg", method.name()));
            experiments::files::write_atomic(&path, svg.as_bytes())?;
            reports_out.push(reports::robot_study::PerturbationReport {
                skill: name.to_string(),
                method: method.name().to_string(),
                claimed_rate: fields::ContractiveSystem::claimed_rate(&loaded.skill),
                recoveries: recoveries
                    .iter()
                    .map(|r| reports::robot_study::RecoveryRow {
                        push: match r.push.kind {
                            study::PushKind::Joint { joint, rad } => {
                                format!("joint {} by {rad} rad", joint + 1)
                            }
                            study::PushKind::Tcp { offset } => format!(
                                "TCP by {:.0} cm",
                                100.0 * nalgebra::Vector3::from(offset).norm()
                            ),
                        },
                        at_s: r.push.at,
                        joint_distance: r.joint_distance,
                        tcp_distance: r.tcp_distance,
                        measured_rate: r.measured_rate,
                        back_within_1cm_s: r.back_within_1cm_s,
                        d_min_true: r.d_min_true,
                    })
                    .collect(),
                reached: pushed.reached,
                final_tcp_distance: series.last().map_or(f64::NAN, |p| p.tcp_distance),
                durations_s: [calm.duration(), pushed.duration()],
            });
        }
    }
    Ok(reports_out)
}
