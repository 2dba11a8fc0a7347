//! The dishwasher study's demonstrations (issue 24, first part; decision 0022): the six skill
//! scripts of `data/dishwasher/skills/` read, turned into joint-space demonstrations
//! (`workcell::demonstrate`), measured against the requirements (`workcell::audit`) and
//! written as CSV per demonstration, a report and the Fig. 16 picture.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use formats::demo_csv::DemoTable;
use kinematics_panda::{Panda, RobotHulls};
use nalgebra::Point3;
use rayon::prelude::*;
use scene::{Scene, SkillScript};
use serde::Serialize;
use workcell::{Demo, DemoAudit};

/// Where the skill scripts live, from the workspace root.
pub const SKILLS_DIR: &str = "data/dishwasher/skills";

/// What every demonstration must satisfy (issue 24), checked by the tests and reported.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Requirements {
    /// Largest inverse-kinematics position residual (m).
    pub ik_position: f64,
    /// Largest orientation residual (rad).
    pub ik_angle: f64,
    /// Smallest distance of a joint from its limits (rad).
    pub limit_margin: f64,
    /// Largest joint speed over the Panda's limit.
    pub speed_ratio: f64,
    /// Smallest clearance from the kitchen, touched parts aside (m).
    pub clearance: f64,
    /// Largest distance between two demonstrations' goals (m).
    pub goal_spread: f64,
}

/// Issue 24's numbers: 1 mm and 0.5°, 0.05 rad from the limits (the inverse kinematics'
/// margin), the speed limits, 2 cm from the kitchen, goals within 1 cm.
pub const REQUIRED: Requirements = Requirements {
    ik_position: 1e-3,
    ik_angle: 0.5 * std::f64::consts::PI / 180.0,
    limit_margin: 0.05 - 1e-9,
    speed_ratio: 1.0,
    clearance: 0.02,
    goal_spread: 0.01,
};

/// One skill's demonstrations and their measurements.
#[derive(Debug, Clone)]
pub struct SkillDemos {
    /// The script's file stem (`place-cup`).
    pub file: String,
    /// The script.
    pub script: SkillScript,
    /// The demonstrations.
    pub demos: Vec<Demo>,
    /// Each one's measurements.
    pub audits: Vec<DemoAudit>,
    /// The largest distance between two goals (m).
    pub goal_spread: f64,
}

impl SkillDemos {
    /// The worst of the demonstrations' measurements, as [`Requirements`] reads them.
    pub fn worst(&self) -> Requirements {
        let fold = |f: fn(&DemoAudit) -> f64, max: bool| {
            let it = self.audits.iter().map(f);
            if max {
                it.fold(0.0, f64::max)
            } else {
                it.fold(f64::INFINITY, f64::min)
            }
        };
        Requirements {
            ik_position: fold(|a| a.ik_position, true),
            ik_angle: fold(|a| a.ik_angle, true),
            limit_margin: fold(|a| a.limit_margin, false),
            speed_ratio: fold(|a| a.speed_ratio, true),
            clearance: fold(|a| a.clearance, false),
            goal_spread: self.goal_spread,
        }
    }

    /// Which requirements the worst measurement misses, in words (empty: all met).
    pub fn misses(&self) -> Vec<String> {
        let w = self.worst();
        let r = REQUIRED;
        let mut out = Vec::new();
        let mut check = |ok: bool, what: String| {
            if !ok {
                out.push(what);
            }
        };
        check(
            w.ik_position <= r.ik_position,
            format!("IK residual {:.2} mm", 1e3 * w.ik_position),
        );
        check(
            w.ik_angle <= r.ik_angle,
            format!("IK residual {:.2}°", w.ik_angle.to_degrees()),
        );
        check(
            w.limit_margin >= r.limit_margin,
            format!("{:.3} rad from a limit", w.limit_margin),
        );
        check(
            w.speed_ratio <= r.speed_ratio,
            format!("{:.2} × a joint's speed limit", w.speed_ratio),
        );
        check(
            w.clearance >= r.clearance,
            format!("{:.1} mm from the kitchen", 1e3 * w.clearance),
        );
        check(
            w.goal_spread < r.goal_spread,
            format!("goals {:.1} mm apart", 1e3 * w.goal_spread),
        );
        out
    }
}

/// The skill scripts of `dir` (`*.json`), by file name.
pub fn read_scripts(dir: &Path) -> Result<Vec<(String, SkillScript)>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading the skill scripts in {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    if files.is_empty() {
        bail!("no skill scripts (*.json) in {}", dir.display());
    }
    files
        .iter()
        .map(|p| {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            let script = formats::skill_script::parse_skill_script(&text)
                .with_context(|| format!("{}", p.display()))?;
            let stem = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            Ok((stem, script))
        })
        .collect()
}

/// Every script's demonstrations, measured (skills in parallel); `progress` hears each skill
/// as it finishes.
pub fn demonstrate_all(
    panda: &Panda,
    hulls: &RobotHulls,
    scene: &Scene,
    scripts: &[(String, SkillScript)],
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Vec<SkillDemos>> {
    let done: Vec<Result<SkillDemos>> = scripts
        .par_iter()
        .map(|(file, script)| {
            let demos = workcell::demonstrate(panda, scene, script)
                .with_context(|| format!("demonstrating {file}"))?;
            let audits = demos
                .iter()
                .map(|d| workcell::audit(panda, hulls, scene, script, d))
                .collect::<Result<Vec<_>, _>>()
                .with_context(|| format!("measuring {file}"))?;
            let goal_spread = workcell::goal_spread(&demos);
            progress(file);
            Ok(SkillDemos {
                file: file.clone(),
                script: script.clone(),
                demos,
                audits,
                goal_spread,
            })
        })
        .collect();
    // Every skill that fails says why, not only the first.
    let failed: Vec<String> = done
        .iter()
        .filter_map(|r| r.as_ref().err().map(|e| format!("{e:#}")))
        .collect();
    if !failed.is_empty() {
        bail!("{}", failed.join("\n"));
    }
    Ok(done.into_iter().filter_map(Result::ok).collect())
}

/// A skill's demonstrations as the skill models' training data: the arm's joints (7-D) in
/// time, named `dishwasher:<file>`.
pub fn skill_data(skill: &SkillDemos) -> Result<scenario::skill::SkillData> {
    let demos = skill
        .demos
        .iter()
        .map(|d| fields::Trajectory::from_vectors(d.times.clone(), &d.q))
        .collect::<Result<Vec<_>, _>>()
        .with_context(|| format!("the demonstrations of {}", skill.file))?;
    Ok(scenario::skill::SkillData {
        name: format!("dishwasher:{}", skill.file),
        dt: 1.0 / skill.script.rate,
        demos,
    })
}

/// The demonstrations of the scripts of `dir` whose file stem is `which` (`all`: every
/// one), made and measured; an unknown skill names the ones there are.
pub fn demonstrate_named(
    dir: &Path,
    which: &str,
    panda: &Panda,
    hulls: &RobotHulls,
    scene: &Scene,
) -> Result<Vec<SkillDemos>> {
    let mut scripts = read_scripts(dir)?;
    if which != "all" {
        let names: Vec<String> = scripts.iter().map(|(f, _)| f.clone()).collect();
        scripts.retain(|(f, _)| f == which);
        if scripts.is_empty() {
            bail!(
                "no skill script {which:?} in {}: there are {}",
                dir.display(),
                names.join(", ")
            );
        }
    }
    demonstrate_all(panda, hulls, scene, &scripts, &|_| {})
}

/// A demonstration as its CSV table: the joints, the TCP reached (forward kinematics) and
/// the kitchen's joints.
pub fn demo_table(panda: &Panda, demo: &Demo) -> Result<DemoTable> {
    let tcp = panda.link("panda_hand_tcp")?;
    let names: Vec<String> = demo
        .states
        .first()
        .map(|s| s.keys().cloned().collect())
        .unwrap_or_default();
    Ok(DemoTable {
        times: demo.times.clone(),
        joints: demo
            .q
            .iter()
            .map(|q| std::array::from_fn(|i| q[i]))
            .collect(),
        tcp: demo
            .q
            .iter()
            .map(|q| {
                let p = *panda.forward_kinematics(q).get(tcp);
                let (t, r) = (p.translation.vector, p.rotation.coords);
                [t.x, t.y, t.z, r.w, r.x, r.y, r.z]
            })
            .collect(),
        scene: names
            .iter()
            .map(|n| {
                let column = demo.states.iter().map(|s| s[n]).collect();
                (n.clone(), column)
            })
            .collect(),
    })
}

/// One skill's entry of `report.json`.
#[derive(Debug, Serialize)]
struct SkillEntry<'a> {
    file: &'a str,
    name: &'a str,
    demos: usize,
    samples: Vec<usize>,
    duration_s: Vec<f64>,
    worst: Requirements,
    misses: Vec<String>,
    nearest: Vec<String>,
}

/// `report.json`: per skill the worst measurements against [`REQUIRED`] and where each
/// demonstration comes nearest the kitchen.
pub fn report_json(skills: &[SkillDemos]) -> String {
    let entries: Vec<SkillEntry<'_>> = skills
        .iter()
        .map(|s| SkillEntry {
            file: &s.file,
            name: &s.script.name,
            demos: s.demos.len(),
            samples: s.demos.iter().map(|d| d.times.len()).collect(),
            duration_s: s
                .demos
                .iter()
                .map(|d| d.times.last().copied().unwrap_or(0.0))
                .collect(),
            worst: s.worst(),
            misses: s.misses(),
            nearest: s
                .audits
                .iter()
                .map(|a| {
                    format!(
                        "{:.1} mm, sample {}, {:?} and {}",
                        1e3 * a.clearance,
                        a.nearest.0,
                        a.nearest.1,
                        a.nearest.2
                    )
                })
                .collect(),
        })
        .collect();
    let doc = serde_json::json!({ "required": REQUIRED, "skills": entries });
    serde_json::to_string_pretty(&doc).expect("the report serialises")
}

/// Fig. 16: every skill's TCP paths over its kitchen.
pub fn figure(panda: &Panda, scene: &Scene, skills: &[SkillDemos]) -> Result<String> {
    let tcp = panda.link("panda_hand_tcp")?;
    let posed = skills
        .iter()
        .map(|s| {
            let kitchen = workcell::script_scene(scene, &s.script)?;
            let state = s
                .demos
                .first()
                .and_then(|d| d.states.first())
                .cloned()
                .unwrap_or_default();
            Ok(kitchen.posed(&state)?)
        })
        .collect::<Result<Vec<_>, workcell::WorkcellError>>()?;
    let panels: Vec<reports::scene_view::DemoPanel<'_>> = skills
        .iter()
        .zip(&posed)
        .map(|(s, p)| reports::scene_view::DemoPanel {
            name: &s.script.name,
            posed: p,
            paths: s
                .demos
                .iter()
                .map(|d| {
                    d.q.iter()
                        .map(|q| {
                            Point3::from(panda.forward_kinematics(q).get(tcp).translation.vector)
                        })
                        .collect()
                })
                .collect(),
        })
        .collect();
    reports::scene_view::demos_svg("the skills' demonstrations (Fig. 16, simulated)", &panels)
}

/// Writes `out/<skill>-<k>.csv` (demonstration `k`), `out/report.json` and `out/fig16.svg`,
/// together or not at all.
pub fn write(out: &Path, panda: &Panda, scene: &Scene, skills: &[SkillDemos]) -> Result<()> {
    let svg = figure(panda, scene, skills)?;
    let report = report_json(skills);
    crate::files::write_together(out, |dir| -> Result<()> {
        for s in skills {
            for (k, d) in s.demos.iter().enumerate() {
                let csv = formats::demo_csv::render(&demo_table(panda, d)?);
                let name = format!("{}-{k}.csv", s.file);
                crate::files::write_atomic(&dir.join(name), csv.as_bytes())?;
            }
        }
        crate::files::write_atomic(&dir.join("report.json"), report.as_bytes())?;
        crate::files::write_atomic(&dir.join("fig16.svg"), svg.as_bytes())?;
        Ok(())
    })?;
    Ok(())
}
