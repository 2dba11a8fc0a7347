//! `cargo xtask avoid`: one obstacle-avoidance scenario on a LASA skill.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use experiments::lasa::LasaDataset;
use experiments::sdf_fit::{BpSettings, MlpSettings, SdfSpec};
use scenario::avoid::{self, AvoidConfig, Method, SdfKind};
use scenario::obstacles::ObstacleKind;

use crate::progress::Progress;

/// Modulation on the command line: `scenario::avoid::Method` plus `dt-hm`, the diffeomorphic
/// transform on its original field (a method and a field in one name), so not the library
/// enum itself.
#[derive(Clone, Copy, ValueEnum)]
pub enum MethodArg {
    /// Coordinate change (27).
    Sdc,
    /// Differential coordinate change (26).
    Sddc,
    /// Baseline: modulation matrix (34).
    Mm,
    /// Baseline: repulsive potential field (37)-(38).
    Arpf,
    /// Baseline: diffeomorphic transform, natural-gradient pullback (36).
    Dt,
    /// Baseline: the diffeomorphic transform on a Hilbert map, as in the original (= dt with
    /// --sdf hm).
    DtHm,
}

/// The options of `avoid`.
#[derive(clap::Args)]
pub struct AvoidArgs {
    /// LASA shape (case-insensitive).
    #[arg(long, default_value = "Sine")]
    pub shape: String,
    /// circle, box, triangle or arc.
    #[arg(long, default_value = "circle")]
    pub obstacle: String,
    /// Obstacle centre X,Y in dataset units (default: half-way along the skill's rollout from
    /// demo 1's start).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub at: Option<Vec<f64>>,
    /// Obstacle size in dataset units (longer side of its bounding box, a circle's diameter;
    /// default 0.2 × the shape's extent, i.e. a circle of radius 0.1 × extent).
    #[arg(long)]
    pub size: Option<f64>,
    /// Method: the SDT (sdc, sddc) or a baseline (mm, arpf, dt, dt-hm).
    #[arg(long, value_enum, default_value = "sdc")]
    pub method: MethodArg,
    /// Multiply the barrier by the swept factor (20)/(21).
    #[arg(long)]
    pub swept: bool,
    /// Friction (28)-(29) with this β (scene units).
    #[arg(long)]
    pub friction: Option<f64>,
    /// Distance field used by the method.
    #[arg(long, value_enum, default_value = "gp")]
    pub sdf: scenario::avoid::SdfKind,
    /// Flow solver.
    #[arg(long, value_enum, default_value = "convex")]
    pub solver: scenario::avoid::SolverKind,
    /// Steps of the Euler and RK4 flow solvers.
    #[arg(long, default_value_t = 10)]
    pub flow_steps: usize,
    /// Barrier gain (scene units; default 0.1 for SDC, 0.05 for SDDC).
    #[arg(long)]
    pub s_grad: Option<f64>,
    /// Safety distance t_save (scene units, the shape spans 10).
    #[arg(long, default_value_t = 0.1)]
    pub t_save: f64,
    /// Compact support START,END of the barrier (scene units): SDC then keeps the goal.
    #[arg(long, value_delimiter = ',', num_args = 1)]
    pub support: Option<Vec<f64>>,
    /// Also audit the method's contraction around the obstacle (DIR/audit.json).
    #[arg(long)]
    pub audit: bool,
    /// Skill training epochs (NCDS).
    #[arg(long, default_value_t = ncds::TrainConfig::default().epochs)]
    pub epochs: usize,
    /// The skill model: `flow` (contractive by construction in its own metric and
    /// following its demonstrations; decision 0018) or `ncds` (the paper's).
    #[arg(long, value_enum, default_value_t = scenario::skill::SkillKind::Flow)]
    pub skill: scenario::skill::SkillKind,
    #[command(flatten)]
    pub cache: crate::CacheDir,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
}

/// `--at` must lie within this many extents of the middle of the shape's demonstrations.
const AT_RANGE: f64 = 10.0;

/// The canonical field of `obstacle` of `kind`: the exact primitive, a Bernstein or network fit
/// (cached, with a progress bar) or a Hilbert map (fitted on the spot), with a line saying what
/// it is and how good, and for the cached fits the seconds their fit took (recorded when it
/// ran).
pub(crate) fn learned_field(
    obstacle: ObstacleKind,
    kind: SdfKind,
    cache: &Path,
) -> Result<(avoid::CanonicalSdf, String, Option<f64>)> {
    Ok(match kind {
        SdfKind::Gp => (
            avoid::canonical(kind, obstacle, None)?,
            format!("exact field of the {}", obstacle.name()),
            None,
        ),
        SdfKind::Hm => {
            let (map, r) = experiments::sdf_fit::fit_hilbert(obstacle)?;
            (
                avoid::CanonicalSdf::Occupancy(map),
                format!(
                    "Hilbert map of the {}: {} centres, {} Newton steps{}, {:.2} s; held-out grid {:.2} % right, near the surface {:.2} %, boundary Hausdorff {:.4}",
                    obstacle.name(),
                    r.centres,
                    r.iterations,
                    if r.converged { "" } else { " (not converged)" },
                    r.fit_seconds,
                    100.0 * r.grid_accuracy,
                    100.0 * r.band_accuracy,
                    r.hausdorff
                ),
                None,
            )
        }
        SdfKind::Bp | SdfKind::Mlp => {
            let spec = if kind == SdfKind::Bp {
                SdfSpec::Bp(BpSettings::default())
            } else {
                SdfSpec::Mlp(MlpSettings::default())
            };
            let b = Progress::new(
                MlpSettings::default().train.epochs as u64,
                format!("{} {}", obstacle.name(), kind.name()),
                "epochs",
            );
            let (field, report) =
                experiments::sdf_fit::fit_or_load(obstacle, &spec, cache, |e, l| {
                    b.set_position(e as u64 + 1);
                    b.set_message(format!("loss {l:.3e}"));
                })?;
            b.finish_and_clear();
            let line = format!(
                "{} field of the {}: {} (near-band MAE {:.3} % of its size)",
                kind.name(),
                obstacle.name(),
                if report.cached { "cached" } else { "fitted" },
                100.0 * report.validation.band_mae
            );
            (
                avoid::canonical(kind, obstacle, Some(field))?,
                line,
                Some(report.fit_seconds),
            )
        }
    })
}

/// Runs the command.
pub fn run(data: &LasaDataset, a: AvoidArgs) -> Result<()> {
    let cache = crate::workspace_root().join(&a.cache.dir);
    let shape = data.load(&a.shape)?;
    let obstacle = experiments::sdf_fit::obstacle(&a.obstacle)?;
    let sdf = match (a.method, a.sdf) {
        (MethodArg::DtHm, SdfKind::Gp | SdfKind::Hm) => SdfKind::Hm,
        (MethodArg::DtHm, _) => bail!("--method dt-hm runs on the Hilbert map: drop --sdf"),
        (_, kind) => kind,
    };
    // The scenario.
    let ext = scenario::skill::extent(&shape);
    let center = match &a.at {
        Some(v) if v.len() == 2 => {
            // The scene: an obstacle farther than this from the demonstrations never meets
            // the skill, and its coordinates would only lose the scene frame's digits.
            let mid = [0.5 * (ext.lo[0] + ext.hi[0]), 0.5 * (ext.lo[1] + ext.hi[1])];
            let off = (v[0] - mid[0]).hypot(v[1] - mid[1]);
            if off.is_nan() || off > AT_RANGE * ext.size {
                bail!(
                    "--at {},{} is {off:.3e} from the middle of {}'s demonstrations, more than {AT_RANGE} × their extent ({:.3}): place the obstacle in the scene",
                    formats::fmt(v[0]),
                    formats::fmt(v[1]),
                    shape.name,
                    ext.size
                );
            }
            [v[0], v[1]]
        }
        Some(v) => bail!("--at takes two numbers X,Y (got {})", v.len()),
        // Replaced by the midpoint of the skill's path once the skill is known.
        None => [0.0, 0.0],
    };
    let method = match a.method {
        MethodArg::Sdc => Method::Sdc,
        MethodArg::Sddc => Method::Sddc,
        MethodArg::Mm => Method::Mm,
        MethodArg::Arpf => Method::Arpf,
        MethodArg::Dt | MethodArg::DtHm => Method::Dt,
    };
    if let Some(size) = a.size
        && size > ext.size
    {
        bail!(
            "--size {} is larger than {}'s extent ({:.3}): the obstacle would cover the whole scene",
            formats::fmt(size),
            shape.name,
            ext.size
        );
    }
    let mut config = AvoidConfig::new(obstacle, center, a.size.unwrap_or(0.2 * ext.size), method);
    config.swept = a.swept;
    config.friction = a.friction;
    config.sdf = sdf;
    config.solver = a.solver;
    config.flow_steps = a.flow_steps;
    if let Some(s) = a.s_grad {
        config.s_grad = s;
    }
    config.t_save = a.t_save;
    config.support = match &a.support {
        None => None,
        Some(v) if v.len() == 2 => Some([v[0], v[1]]),
        Some(v) => bail!("--support takes two numbers START,END (got {})", v.len()),
    };
    config.validate()?;
    // A bad --out fails here, before the training and the rollouts.
    experiments::files::check_output_dir(&a.out).with_context(|| {
        format!(
            "--out {}: not a directory this run can write into",
            a.out.display()
        )
    })?;
    // The skill, trained once per shape and settings.
    let (skill, skill_dir, hit) =
        crate::train_skill::trained_skill(&shape, a.skill, a.epochs, &cache)?;
    eprintln!(
        "skill {}: {} ({})",
        shape.name,
        if hit { "cached" } else { "trained" },
        skill_dir.display()
    );
    // The distance field.
    let (learned, description, _) = learned_field(obstacle, sdf, &cache)?;
    eprintln!("{description}");
    if a.at.is_none() {
        config.center = avoid::default_center(&shape, &skill, &config)?;
    }
    let (report, log) = avoid::run(
        &shape,
        &skill,
        &learned,
        &config,
        &experiments::WallClock::start(),
    )?;
    write_outputs(&a.out, &shape, &skill, &learned, &report, &log)?;
    print_summary(&report);
    if a.audit {
        let r = scenario::method_audit::audit(
            &shape,
            &skill,
            &learned,
            &config,
            &scenario::method_audit::AuditConfig::default(),
        )
        .context("auditing the method's contraction")?;
        crate::write(
            &a.out.join("audit.json"),
            &serde_json::to_string_pretty(&r)?,
        )?;
        print_audit(&r);
    }
    Ok(())
}

fn write_outputs(
    out: &Path,
    shape: &formats::lasa::Shape,
    skill: &scenario::skill::Skill<2>,
    learned: &avoid::CanonicalSdf,
    report: &avoid::AvoidReport,
    log: &formats::mcap_log::RolloutLog,
) -> Result<()> {
    // All three or none: a failing figure leaves the previous run's files as they were.
    experiments::files::write_together(out, |stage| -> Result<()> {
        experiments::files::write_log(&stage.join("rollouts.mcap"), log)?;
        crate::write(
            &stage.join("metrics.json"),
            &serde_json::to_string_pretty(report)?,
        )?;
        let svg = reports::avoid::figure(shape, skill, learned, report, log)
            .context("drawing field.svg")?;
        crate::write(&stage.join("field.svg"), &svg)
    })?;
    eprintln!(
        "wrote {}/{{rollouts.mcap, metrics.json, field.svg}}",
        out.display()
    );
    Ok(())
}

fn print_audit(r: &scenario::method_audit::MethodAudit) {
    let pct = |v: f64| format!("{:.1} %", 100.0 * v);
    println!(
        "audit {} on {} grid points ({} undefined): skill λ ≥ 0 on {}; identity metric: λ ≥ 0 on {}, contraction broken on {} (max λ {:.3} 1/s)",
        r.method,
        r.points,
        r.undefined,
        pct(r.skill_non_negative),
        pct(r.identity.non_negative),
        pct(r.identity.broken),
        r.identity.max
    );
    if let Some(m) = r.own_metric {
        println!(
            "  metric J_ψᵀJ_ψ: λ ≥ 0 on {}, broken on {}, max |λ − λ_skill(ψ)| {:.3e} 1/s",
            pct(m.non_negative),
            pct(m.broken),
            m.max_abs_difference
        );
    }
    println!(
        "  pairs 1 % apart: skill rate ≥ {:.3} 1/s growth ≤ {:.3}; method rate ≥ {:.3} 1/s growth ≤ {:.3}{}",
        r.skill_pairs.rate_min,
        r.skill_pairs.growth_max,
        r.pairs.rate_min,
        r.pairs.growth_max,
        r.pairs_own_metric
            .map(|p| format!(" (in ψ: growth ≤ {:.3})", p.growth_max))
            .unwrap_or_default()
    );
}

fn print_summary(r: &avoid::AvoidReport) {
    println!(
        "{} {} at ({}, {}), size {} (dataset units){}",
        r.shape,
        r.config.obstacle.name(),
        formats::fmt(r.config.center[0]),
        formats::fmt(r.config.center[1]),
        formats::fmt(r.config.size),
        if r.config.extra.is_empty() {
            String::new()
        } else {
            format!(", and {} more", r.config.extra.len())
        }
    );
    println!(
        "| demo | D_min [dataset units, mm] | collision-free | reached goal | stalled | final offset [% ext] | DTWD [dataset units, mm] | VM [rad] | flagged [%] | steps |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for p in &r.pairs {
        println!(
            "| {} | {:.3} | {} | {} | {} | {:.3} | {:.1} | {:.3} | {:.1} | {} |",
            p.demo,
            p.dmin,
            p.collision_free,
            p.reached_goal,
            p.stalled,
            100.0 * p.final_offset_rel,
            p.dtwd,
            p.vm,
            100.0 * p.flagged_fraction,
            p.steps
        );
    }
    println!(
        "all collision-free: {}, all reached the goal: {}, equilibrium offset {:.3} % of the extent, base rollouts crossing the obstacle: {:.0} %, {:.1} µs per control step",
        r.all_collision_free,
        r.all_reached_goal,
        100.0 * r.equilibrium_offset_rel,
        100.0 * r.base_collision_fraction,
        r.step_us
    );
}
