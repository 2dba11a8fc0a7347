//! The contraction audit of a modulated field (issue 6; the skill's own audit is
//! [`crate::skill`]'s): does a method keep the contraction its skill has, in the identity metric
//! and in the method's own metric?
//!
//! On a grid around the obstacle the largest eigenvalue of the symmetric part of the method's
//! Jacobian is compared with the skill's at the same point; for the flow-based methods (SDC,
//! SDDC, DT) also the generalised Jacobian `F = (Θ̇ + Θ Df_m) Θ⁻¹` of the metric `ΘᵀΘ`,
//! `Θ = J_ψ`, which for SDC is the skill's Jacobian at `ψ(y)` exactly (the coordinate change
//! preserves contraction; this module measures it rather than assuming it). Pairs of executed
//! rollouts started 1 % of the extent apart give the empirical rate.

use anyhow::{Context, Result};
use fields::{ContractiveSystem, FieldError, Matrix, Samples, Trajectory, Vector, VectorField, fd};
use formats::lasa::Shape;
use metrics::contraction::{grid, max_symmetric_eigenvalue, pair_convergence};
use serde::{Deserialize, Serialize};

use crate::avoid::{
    AvoidConfig, CanonicalSdf, InScene, Method, MethodField, SCENE_EXTENT, ScenarioMethod,
    SceneFrame, method_step, scenario_controller, scenario_field,
};
use crate::skill::{extent, mean_demo_speed, rollout_steps};

/// Settings of [`audit`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AuditConfig {
    /// Grid points per axis.
    pub grid: usize,
    /// The grid spans the obstacle's centre ± this many obstacle sizes.
    pub half_width_sizes: f64,
    /// Pair offset as a fraction of the extent.
    pub pair_offset: f64,
    /// Finite-difference step, scene units.
    pub step: f64,
}

impl Default for AuditConfig {
    fn default() -> Self {
        Self {
            grid: 40,
            half_width_sizes: 1.5,
            pair_offset: 0.01,
            step: 1e-5,
        }
    }
}

/// Largest symmetric eigenvalues of a method against a reference, over the defined points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EigenComparison {
    /// Fraction of points with eigenvalue `≥ 0` (not contracting there).
    pub non_negative: f64,
    /// Largest eigenvalue (1/s).
    pub max: f64,
    /// Fraction of the points where the reference contracts (`< 0`) and the method does not.
    pub broken: f64,
    /// Largest increase over the reference (1/s).
    pub max_increase: f64,
    /// Largest `|method − reference|` (1/s): 0 up to finite-difference error when the method
    /// keeps the reference's rate exactly.
    pub max_abs_difference: f64,
}

/// Empirical convergence of executed rollout pairs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairSummary {
    /// Smallest rate `−ln(d(T)/d(0))/T` over the pairs (1/s; positive: converging).
    pub rate_min: f64,
    /// Largest `max_t d(t)/d(0)`.
    pub growth_max: f64,
}

/// The audit of one scenario's method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodAudit {
    /// Method label (e.g. `SDC_inv`).
    pub method: String,
    /// Grid points evaluated.
    pub points: usize,
    /// Of the grid, points inside the margin or where the method is undefined (skipped).
    pub undefined: usize,
    /// The skill alone at the same points: fraction with eigenvalue `≥ 0`.
    pub skill_non_negative: f64,
    /// The method in the identity metric against the skill at the same point.
    pub identity: EigenComparison,
    /// The method in the metric `J_ψᵀJ_ψ` against the skill at `ψ(y)` (flow methods only).
    pub own_metric: Option<EigenComparison>,
    /// The skill's executed pairs.
    pub skill_pairs: PairSummary,
    /// The method's executed pairs, distances in the scene.
    pub pairs: PairSummary,
    /// The method's executed pairs, distances between `ψ` of the states (flow methods only).
    pub pairs_own_metric: Option<PairSummary>,
}

fn compare(values: &[(f64, f64)]) -> EigenComparison {
    let n = values.len().max(1) as f64;
    let mut c = EigenComparison {
        non_negative: 0.0,
        max: f64::NEG_INFINITY,
        broken: 0.0,
        max_increase: f64::NEG_INFINITY,
        max_abs_difference: 0.0,
    };
    for &(m, r) in values {
        c.non_negative += f64::from(u8::from(m >= 0.0)) / n;
        c.broken += f64::from(u8::from(r < 0.0 && m >= 0.0)) / n;
        c.max = c.max.max(m);
        c.max_increase = c.max_increase.max(m - r);
        c.max_abs_difference = c.max_abs_difference.max((m - r).abs());
    }
    c
}

/// The generalised Jacobian `(Θ̇ + Θ Df) Θ⁻¹` of `field` in the metric `ΘᵀΘ`, `Θ = J_ψ`, by
/// central differences (`Θ̇` along the flow of `field`).
fn metric_jacobian(
    field: &ScenarioMethod<'_, '_>,
    z: &Vector<2>,
    h: f64,
) -> Result<Matrix<2>, FieldError> {
    let flow = &field.field.flow;
    let theta = flow.flow(z)?.jacobian;
    let f = field.velocity(z)?;
    let df = fd::jacobian_result(|y| field.velocity(y), z, h)?;
    let tau = h / f.norm().max(1e-12);
    let ahead = flow.flow(&(z + tau * f))?.jacobian;
    let behind = flow.flow(&(z - tau * f))?.jacobian;
    let theta_dot = (ahead - behind) / (2.0 * tau);
    let inv = theta.try_inverse().ok_or(FieldError::Singular {
        what: "the flow Jacobian",
    })?;
    Ok((theta_dot + theta * df) * inv)
}

fn pair_summary(pairs: &[(Vec<Vector<2>>, Vec<Vector<2>>)], dt: f64) -> Result<PairSummary> {
    let mut s = PairSummary {
        rate_min: f64::INFINITY,
        growth_max: 0.0,
    };
    for (a, b) in pairs {
        let traj = |v: &[Vector<2>]| -> Result<Trajectory> {
            let times = (0..v.len()).map(|k| k as f64 * dt).collect();
            Ok(Trajectory::new(times, Samples::from_vectors(v)?)?)
        };
        let p = pair_convergence(&traj(a)?, &traj(b)?)?;
        s.rate_min = s.rate_min.min(p.rate);
        s.growth_max = s.growth_max.max(p.max_growth);
    }
    Ok(s)
}

/// Audits the method of `config` on `shape`'s skill (scene frame; rates in 1/s).
pub fn audit(
    shape: &Shape,
    skill: &crate::skill::Skill<2>,
    learned: &CanonicalSdf,
    config: &AvoidConfig,
    audit: &AuditConfig,
) -> Result<MethodAudit> {
    let ext = extent(shape);
    let frame = SceneFrame::new(&skill.attractor(), &ext);
    let in_scene = InScene { skill, frame };
    let field = scenario_field(in_scene, learned, config, mean_demo_speed(shape))?;
    let method = MethodField {
        field: &field,
        method: config.method,
        t_safe: config.t_save,
    };
    let flow_based = matches!(config.method, Method::Sdc | Method::Sddc | Method::Dt);
    // The grid around the obstacle.
    let center = frame.to_scene(&Vector::<2>::from(config.center));
    let half = Vector::<2>::repeat(audit.half_width_sizes * config.size / frame.scale);
    let (mut identity, mut own) = (Vec::new(), Vec::new());
    let (mut points, mut undefined, mut skill_non_negative) = (0usize, 0usize, 0usize);
    for z in grid(&(center - half), &(center + half), audit.grid) {
        points += 1;
        let gamma = fields::ConfigDistanceField::distance_and_grad_q(&field.flow.distance, &z).0;
        if gamma <= config.t_save {
            undefined += 1;
            continue;
        }
        let Ok(jm) = fd::jacobian_result(|y| method.velocity(y), &z, audit.step) else {
            undefined += 1;
            continue;
        };
        let jm_metric = if flow_based {
            match metric_jacobian(&method, &z, audit.step) {
                Ok(j) => Some(j),
                Err(_) => {
                    undefined += 1;
                    continue;
                }
            }
        } else {
            None
        };
        let reference = max_symmetric_eigenvalue(&in_scene.jacobian(&z)?);
        skill_non_negative += usize::from(reference >= 0.0);
        identity.push((max_symmetric_eigenvalue(&jm), reference));
        if let Some(j) = jm_metric {
            let at = field.flow.flow(&z)?.point;
            let reference = max_symmetric_eigenvalue(&in_scene.jacobian(&at)?);
            own.push((max_symmetric_eigenvalue(&j), reference));
        }
    }
    // Executed pairs from every demonstration's start.
    let steps = rollout_steps(shape, config.horizon_factor);
    let offset = Vector::<2>::repeat(audit.pair_offset * SCENE_EXTENT / 2f64.sqrt());
    let controller = scenario_controller(shape, field, config, &frame);
    let run = |z0: Vector<2>, modulated: bool| -> Result<Vec<Vector<2>>> {
        let mut z = z0;
        let mut out = Vec::with_capacity(steps + 1);
        for _ in 0..=steps {
            out.push(z);
            z = if modulated {
                method_step(&controller, config, &z)?.next
            } else {
                z + shape.dt * in_scene.velocity(&z)?
            };
        }
        Ok(out)
    };
    let (mut skill_pairs, mut pairs, mut metric_pairs) = (Vec::new(), Vec::new(), Vec::new());
    for (i, d) in shape.demos.iter().enumerate() {
        let x0 = d.trajectory.states().vector::<2>(0).context("empty demo")?;
        let z0 = frame.to_scene(&x0);
        skill_pairs.push((run(z0, false)?, run(z0 + offset, false)?));
        let a = run(z0, true).with_context(|| format!("rollout from demo {}", i + 1))?;
        let b = run(z0 + offset, true)?;
        if flow_based {
            // Where the configured solver's flow reaches the barrier the controller executes
            // the Convex map, so that is the map in use there.
            let flow = &controller.field.flow;
            let psi = |v: &[Vector<2>]| -> Result<Vec<Vector<2>>> {
                v.iter()
                    .map(|z| match flow.flow(z) {
                        Err(FieldError::BarrierReached { .. }) => {
                            Ok(flow.flow_with(z, diffeo_flow::FlowSolver::Convex)?.point)
                        }
                        r => Ok(r?.point),
                    })
                    .collect()
            };
            metric_pairs.push((psi(&a)?, psi(&b)?));
        }
        pairs.push((a, b));
    }
    let defined = identity.len().max(1) as f64;
    Ok(MethodAudit {
        method: format!(
            "{} ({}{})",
            config.method.label(),
            config.sdf.name(),
            if config.swept { ", swept" } else { "" }
        ),
        points,
        undefined,
        skill_non_negative: skill_non_negative as f64 / defined,
        identity: compare(&identity),
        own_metric: flow_based.then(|| compare(&own)),
        skill_pairs: pair_summary(&skill_pairs, shape.dt)?,
        pairs: pair_summary(&pairs, shape.dt)?,
        pairs_own_metric: if flow_based {
            Some(pair_summary(&metric_pairs, shape.dt)?)
        } else {
            None
        },
    })
}
