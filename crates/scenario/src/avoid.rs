//! One obstacle-avoidance scenario end to end: a learned LASA skill, one obstacle placed in its
//! workspace, the SDF diffeomorphic transform (SDC or SDDC) driven by an exact or a learned
//! distance field, rollouts from every demonstration start with and without the obstacle, the
//! metrics of every pair, an MCAP log and a figure.
//!
//! The method runs in the *scene frame* (decision 0009): `z = (x − goal) · SCENE_EXTENT / extent`,
//! so every shape spans [`SCENE_EXTENT`] units whatever its dataset units, and the paper's
//! barrier parameters (`s_grad`, `t_save`) mean the same on every shape. Everything written to
//! files is in the dataset's own units.

use std::collections::BTreeMap;

use anyhow::{Context, Result, bail};
use baselines::{Arpf, ModulationMatrix, MultiModulation, NaturalGradientDt};
use diffeo_flow::{
    Avoidance, Barrier, Change, CompactSupport, Controller, ControllerConfig, DistanceJet,
    FlowSolver, Friction, InverseBarrier, ModulatedSkill, Product, Proposal, SdfFlow, Step, Swept,
    Transformed, skill_and_distance,
};
use fields::{
    ConfigDistanceField, ContractiveSystem, DistanceField, DistanceFieldHessian, FieldError,
    KnownAt, Matrix, Placed2, PointRobot, Samples, Scaled, Shape2, Trajectory, Union, Vector,
    VectorField,
};
use formats::lasa::Shape;
use formats::mcap_log::{LogStep, LoggedRollout, Outline, RolloutLog};
use metrics::CurvatureConfig;
use nalgebra::{Const, DimMin};
use serde::{Deserialize, Serialize};

use crate::Clock;
use crate::obstacles::{ObstacleKind, SIZE};
use crate::skill::{Extent, Skill, extent, mean_demo_speed, rollout_steps};

mod config;
pub use config::*;

mod report;
pub use report::*;

mod pair;
pub use pair::*;

mod field;
pub use field::*;

mod step;
pub use step::*;

/// The scene frame: `x = origin + scale · z`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SceneFrame {
    /// The skill's goal, dataset units.
    pub origin: [f64; 2],
    /// Dataset units per scene unit (`extent / SCENE_EXTENT`).
    pub scale: f64,
}

impl SceneFrame {
    /// The frame of a skill with `goal` over a shape of extent `ext`.
    pub fn new(goal: &Vector<2>, ext: &Extent) -> Self {
        Self {
            origin: [goal.x, goal.y],
            scale: ext.size / SCENE_EXTENT,
        }
    }

    /// Dataset → scene.
    pub fn to_scene(&self, x: &Vector<2>) -> Vector<2> {
        (x - Vector::<2>::from(self.origin)) / self.scale
    }

    /// Scene → dataset.
    pub fn to_data(&self, z: &Vector<2>) -> Vector<2> {
        Vector::<2>::from(self.origin) + z * self.scale
    }
}

/// A skill seen in the scene frame: `f_z(z) = f(x(z)) / scale`, `D f_z = D f`.
#[derive(Debug, Clone, Copy)]
pub struct InScene<'a> {
    /// The skill (dataset units).
    pub skill: &'a Skill<2>,
    /// The frame.
    pub frame: SceneFrame,
}

impl VectorField<2> for InScene<'_> {
    fn velocity(&self, z: &Vector<2>) -> Result<Vector<2>, FieldError> {
        Ok(self.skill.velocity(&self.frame.to_data(z))? / self.frame.scale)
    }

    fn jacobian(&self, z: &Vector<2>) -> Result<Matrix<2>, FieldError> {
        self.skill.jacobian(&self.frame.to_data(z))
    }

    fn velocity_and_jacobian(&self, z: &Vector<2>) -> Result<(Vector<2>, Matrix<2>), FieldError> {
        let (v, j) = self.skill.velocity_and_jacobian(&self.frame.to_data(z))?;
        Ok((v / self.frame.scale, j))
    }
}

impl ContractiveSystem<2> for InScene<'_> {
    fn attractor(&self) -> Vector<2> {
        self.frame.to_scene(&self.skill.attractor())
    }

    /// Rates are per second and unchanged by a change of length unit.
    fn claimed_rate(&self) -> Option<f64> {
        self.skill.claimed_rate()
    }

    /// `x = origin + scale · z`: the factor and its derivative scale by `scale`, the
    /// direction `v` in scene units becomes `scale · v` in dataset units.
    fn metric_factor(
        &self,
        z: &Vector<2>,
        v: &Vector<2>,
    ) -> Result<(Matrix<2>, Matrix<2>), FieldError> {
        let s = self.frame.scale;
        let (theta, theta_dot) = self.skill.metric_factor(&self.frame.to_data(z), &(v * s))?;
        Ok((theta * s, theta_dot * s))
    }
}

/// Runs a scenario: rollouts from each demonstration start without the obstacle (the skill,
/// explicit Euler at the demos' sample interval) and with it (the controller, same step).
pub fn run(
    shape: &Shape,
    skill: &Skill<2>,
    learned: &CanonicalSdf,
    config: &AvoidConfig,
    clock: &dyn Clock,
) -> Result<(AvoidReport, RolloutLog)> {
    run_with(shape, skill, learned, config, None, clock)
}

/// The skill's own rollouts (scene frame, `(state, velocity)` per step) from every
/// demonstration's start. They do not depend on the obstacle, so the scenarios of one shape
/// can share them ([`run_with`]) instead of each integrating the skill again.
#[derive(Debug, Clone, PartialEq)]
pub struct SkillRollouts {
    /// The horizon, stop speed and goal radius they were integrated with.
    max_steps: usize,
    stop: f64,
    near: f64,
    paths: Vec<Vec<(Vector<2>, Vector<2>)>>,
}

/// The horizon (steps), the stop speed and the goal radius (scene units) of a scenario.
fn rollout_limits(shape: &Shape, frame: &SceneFrame, config: &AvoidConfig) -> (usize, f64, f64) {
    (
        rollout_steps(shape, config.horizon_factor),
        config.stop_speed_fraction * mean_demo_speed(shape) / frame.scale,
        config.goal_tolerance * SCENE_EXTENT,
    )
}

impl SkillRollouts {
    /// Integrates `skill` from every demonstration's start with `config`'s horizon and stop
    /// rule (explicit Euler at the demonstrations' sample interval, as [`run`] does).
    pub fn new(shape: &Shape, skill: &Skill<2>, config: &AvoidConfig) -> Result<Self> {
        let frame = SceneFrame::new(&skill.attractor(), &extent(shape));
        let (max_steps, stop, near) = rollout_limits(shape, &frame, config);
        let in_scene = InScene { skill, frame };
        let paths = shape
            .demos
            .iter()
            .enumerate()
            .map(|(i, demo)| {
                let x0 = demo
                    .trajectory
                    .states()
                    .vector::<2>(0)
                    .context("empty demonstration")?;
                skill_alone(
                    &in_scene,
                    frame.to_scene(&x0),
                    shape.dt,
                    max_steps,
                    stop,
                    near,
                )
                .with_context(|| format!("the skill alone from demo {}", i + 1))
            })
            .collect::<Result<_>>()?;
        Ok(Self {
            max_steps,
            stop,
            near,
            paths,
        })
    }

    /// The rollout from demonstration `demo` (0-based).
    pub fn path(&self, demo: usize) -> Option<&[(Vector<2>, Vector<2>)]> {
        self.paths.get(demo).map(Vec::as_slice)
    }
}

/// [`run`], taking the skill's own rollouts from `skill_rollouts` where they were made with
/// this scenario's horizon and stop rule and start at its demonstrations' starts (else they are
/// integrated here, as `run` does). They must come from the same skill.
pub fn run_with(
    shape: &Shape,
    skill: &Skill<2>,
    learned: &CanonicalSdf,
    config: &AvoidConfig,
    skill_rollouts: Option<&SkillRollouts>,
    clock: &dyn Clock,
) -> Result<(AvoidReport, RolloutLog)> {
    let ext = extent(shape);
    let goal = skill.attractor();
    let frame = SceneFrame::new(&goal, &ext);
    let speed = mean_demo_speed(shape);
    let in_scene = InScene { skill, frame };
    let field = scenario_field(in_scene, learned, config, speed)?;
    let truth_canonical = CanonicalSdf::Exact(config.obstacle.shape());
    let truth = place(&truth_canonical, config, &frame);
    // Every method alike: an obstacle that reaches the goal (within t_save of it, where the
    // barrier is infinite) leaves no collision-free way to it. SDC's flow used to refuse it
    // and SDDC, MM and ARPF to stall in front of it without a word.
    let at_goal = truth.distance(&Vector::<2>::zeros());
    if at_goal <= config.t_save {
        bail!(
            "the obstacle at {:?} (size {}) reaches the goal {:?}: its distance there is {} scene units, at most t_save = {}; place it elsewhere",
            config.center,
            formats::fmt(config.size),
            [goal.x, goal.y],
            formats::fmt(at_goal),
            config.t_save
        );
    }
    let controller = scenario_controller(shape, field, config, &frame);
    let (max_steps, stop, near) = rollout_limits(shape, &frame, config);
    let shared =
        skill_rollouts.filter(|r| (r.max_steps, r.stop, r.near) == (max_steps, stop, near));
    // The equilibrium of the modulated field (scene frame; the goal is the origin).
    // Where the inverse's iteration does not converge (a fitted field's gradient can be rough
    // far from its box) the goal stands in, and the report says so.
    let (equilibrium, equilibrium_found) = match config.method {
        Method::Sddc | Method::Mm | Method::Arpf => (Vector::<2>::zeros(), true),
        Method::Sdc | Method::Dt => match controller.field.flow.invert(&Vector::<2>::zeros()) {
            Ok(e) => (e, true),
            Err(FieldError::NotConverged { .. }) => (Vector::<2>::zeros(), false),
            Err(e) => {
                return Err(anyhow::Error::new(e)
                    .context("inverting the flow at the goal (is the goal inside the obstacle?)"));
            }
        },
    };
    let mut scenario = config.scenario_metadata(shape.name);
    // What the scenario knows only here: the control period and the skill bent.
    scenario.insert("dt".into(), shape.dt.to_string());
    scenario.insert("skill".into(), skill.kind().name().into());
    let mut log = RolloutLog {
        scenario,
        rollouts: Vec::new(),
        outlines: log_outlines(config, &frame)?,
    };
    let mut pairs = Vec::new();
    let (mut step_seconds, mut step_count) = (0.0, 0usize);
    let learned_distance = &controller.field.flow.distance;
    if let Some(d) = config.only_demo
        && d > shape.demos.len()
    {
        bail!(
            "{} has {} demonstrations, not {d}",
            shape.name,
            shape.demos.len()
        );
    }
    for (i, demo) in shape.demos.iter().enumerate() {
        if config.only_demo.is_some_and(|d| d != i + 1) {
            continue;
        }
        let x0 = demo
            .trajectory
            .states()
            .vector::<2>(0)
            .context("empty demonstration")?;
        let z0 = frame.to_scene(&x0);
        // The log numbers its rollouts from 0 in the order they are written.
        let r = log.rollouts.len();
        let record = |t: f64,
                      z: &Vector<2>,
                      fc: &Vector<2>,
                      fm: &Vector<2>,
                      gamma: f64,
                      flags: Vec<String>| LogStep {
            rollout: r,
            t,
            q: frame.to_data(z).as_slice().to_vec(),
            fc: (fc * frame.scale).as_slice().to_vec(),
            fm: (fm * frame.scale).as_slice().to_vec(),
            gamma: Some(gamma * frame.scale),
            gamma_true: Some(truth.distance(z) * frame.scale),
            flags,
        };
        // Base rollout.
        let own;
        // Shared rollouts serve a demonstration only if they start where it does.
        let alone = match shared
            .and_then(|r| r.path(i))
            .filter(|p| p.first().is_some_and(|(z, _)| *z == z0))
        {
            Some(p) => p,
            None => {
                own = skill_alone(&in_scene, z0, shape.dt, max_steps, stop, near)
                    .with_context(|| format!("the skill alone from demo {}", i + 1))?;
                &own[..]
            }
        };
        let mut base = Vec::new();
        for (k, (z, fc)) in alone.iter().enumerate() {
            let gamma = fields::ConfigDistanceField::distance_and_grad_q(learned_distance, z).0;
            base.push(record(k as f64 * shape.dt, z, fc, fc, gamma, Vec::new()));
        }
        // Modulated rollout.
        let mut modulated = Vec::new();
        let mut z = z0;
        let mut stats = RunOutcome::default();
        let mut speed_at_end = f64::INFINITY;
        for k in 0..=max_steps {
            let start = clock.seconds();
            let s = method_step(&controller, config, &z)
                .with_context(|| format!("controller at step {k} of demo {}", i + 1))?;
            step_seconds += clock.seconds() - start;
            step_count += 1;
            stats.evaluations += s.flow_evaluations;
            if s.condition.is_finite() {
                stats.max_condition = stats.max_condition.max(s.condition);
            }
            speed_at_end = s.velocity.norm();
            let names = s.flags.names().map(str::to_string).collect();
            modulated.push(record(
                k as f64 * shape.dt,
                &z,
                &s.base_velocity,
                &s.velocity,
                s.gamma,
                names,
            ));
            if speed_at_end < stop && (z - equilibrium).norm() <= near {
                stats.converged = true;
                break;
            }
            if k == max_steps {
                break;
            }
            z = s.next;
        }
        stats.stalled = !stats.converged && speed_at_end < stop;
        pairs.push(pair_metrics(
            i + 1,
            &base,
            &modulated,
            &stats,
            &goal,
            &ext,
            config,
        )?);
        log.rollouts.push(LoggedRollout { base, modulated });
    }
    let n = pairs.len().max(1) as f64;
    let report = AvoidReport {
        shape: shape.name.to_string(),
        units: REPORT_UNITS.into(),
        config: config.clone(),
        frame,
        extent: ext,
        goal: [goal.x, goal.y],
        dt: shape.dt,
        all_collision_free: pairs.iter().all(|p| p.collision_free),
        all_reached_goal: pairs.iter().all(|p| p.reached_goal),
        base_collision_fraction: pairs.iter().filter(|p| p.dmin_base <= 0.0).count() as f64 / n,
        max_final_offset_rel: pairs.iter().map(|p| p.final_offset_rel).fold(0.0, f64::max),
        equilibrium: {
            let e = frame.to_data(&equilibrium);
            [e.x, e.y]
        },
        equilibrium_offset_rel: equilibrium.norm() * frame.scale / ext.size,
        equilibrium_found,
        step_us: step_seconds * 1e6 / step_count.max(1) as f64,
        pairs,
    };
    Ok((report, log))
}

/// The skill's own rollout from a demonstration's start (explicit Euler at the demos' sample
/// interval, the base rollout of [`run`]), dataset units.
pub fn skill_rollout(
    shape: &Shape,
    skill: &Skill<2>,
    demo: usize,
    config: &AvoidConfig,
) -> Result<Trajectory> {
    let d = shape.demos.get(demo).context("no such demonstration")?;
    let x0 = d
        .trajectory
        .states()
        .vector::<2>(0)
        .context("empty demonstration")?;
    let states: Vec<Vector<2>> = skill_alone(
        skill,
        x0,
        shape.dt,
        rollout_steps(shape, config.horizon_factor),
        config.stop_speed_fraction * mean_demo_speed(shape),
        config.goal_tolerance * extent(shape).size,
    )?
    .into_iter()
    .map(|(x, _)| x)
    .collect();
    Ok(Trajectory::uniform(
        0.0,
        shape.dt,
        Samples::from_vectors(&states)?,
    )?)
}

/// The skill alone from `x0`: explicit Euler at `dt`, stopped at rest within `near` of the
/// skill's attractor or after `max_steps`; every state with the velocity there.
fn skill_alone<F: ContractiveSystem<2>>(
    f: &F,
    x0: Vector<2>,
    dt: f64,
    max_steps: usize,
    stop: f64,
    near: f64,
) -> Result<Vec<(Vector<2>, Vector<2>)>, FieldError> {
    let goal = f.attractor();
    let mut out = Vec::new();
    let mut x = x0;
    for k in 0..=max_steps {
        let v = f.velocity(&x)?;
        out.push((x, v));
        if (v.norm() < stop && (x - goal).norm() <= near) || k == max_steps {
            break;
        }
        x += dt * v;
    }
    Ok(out)
}

/// The default obstacle centre: half-way (by arc length) along the skill's rollout from
/// demonstration 1's start, so the obstacle blocks what the skill actually does (decision 0009).
pub fn default_center(shape: &Shape, skill: &Skill<2>, config: &AvoidConfig) -> Result<[f64; 2]> {
    point_along(&skill_rollout(shape, skill, 0, config)?, 0.5)
}
