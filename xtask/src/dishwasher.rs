//! `cargo xtask dishwasher-demos`: the dishwasher study's demonstrations from the skill
//! scripts, measured and written with the Fig. 16 picture.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use experiments::dishwasher;
use kinematics_panda::{Panda, RobotHulls, RobotMeshes};

use crate::progress::Progress;

/// Options of `dishwasher-demos`.
#[derive(Debug, clap::Args)]
pub struct DemosArgs {
    /// The skill scripts (`*.json`, docs/skill-script-format.md).
    #[arg(long, default_value = dishwasher::SKILLS_DIR)]
    pub skills: PathBuf,
    /// Output directory: DIR/{<skill>-<k>.csv, report.json, fig16.svg}.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs the command; the scripts' directory is read from `root` when relative.
pub fn demos(args: &DemosArgs, root: &Path) -> Result<()> {
    experiments::files::check_output_dir(&args.out)
        .with_context(|| format!("cannot write into {}", args.out.display()))?;
    let dir = if args.skills.is_relative() && !args.skills.exists() {
        root.join(&args.skills)
    } else {
        args.skills.clone()
    };
    let scripts = dishwasher::read_scripts(&dir)?;
    let panda = Panda::new();
    let hulls = RobotHulls::new(&RobotMeshes::new(&panda)?)?;
    let scene = scene::Scene::from_spec(scene::kitchen::kitchen())?;
    let bar = Progress::new(scripts.len() as u64, "demonstrations", "skills");
    let skills = dishwasher::demonstrate_all(&panda, &hulls, &scene, &scripts, &|file| {
        bar.inc(1);
        bar.set_message(file.to_string());
    })?;
    bar.finish_and_clear();
    dishwasher::write(&args.out, &panda, &scene, &skills)?;
    for s in &skills {
        let w = s.worst();
        let misses = s.misses();
        println!(
            "{}: {} demonstrations, IK ≤ {:.3} mm / {:.3}°, ≥ {:.3} rad from the limits, ≤ {:.2} × speed limit, ≥ {:.1} mm from the kitchen, goals {:.1} mm apart{}",
            s.script.name,
            s.demos.len(),
            1e3 * w.ik_position,
            w.ik_angle.to_degrees(),
            w.limit_margin,
            w.speed_ratio,
            1e3 * w.clearance,
            1e3 * w.goal_spread,
            if misses.is_empty() {
                String::new()
            } else {
                format!(" — MISSES: {}", misses.join(", "))
            }
        );
    }
    println!("wrote {}", args.out.display());
    Ok(())
}
