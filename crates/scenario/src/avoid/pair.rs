//! A rollout pair's metrics: the logged steps as trajectories and velocities, and DTWD, RFC,
//! MJ, VM and D_min against the ground truth.

use super::*;

/// The `(t, q)` trajectory of logged steps.
pub fn trajectory(steps: &[LogStep]) -> Result<Trajectory> {
    let times = steps.iter().map(|s| s.t).collect();
    let flat = steps.iter().flat_map(|s| s.q.iter().copied()).collect();
    let dim = steps.first().map_or(2, |s| s.q.len());
    Ok(Trajectory::new(times, Samples::from_flat(dim, flat)?)?)
}

fn velocities(steps: &[LogStep], modulated: bool) -> Result<Samples> {
    let dim = steps.first().map_or(2, |s| s.q.len());
    let flat = steps
        .iter()
        .flat_map(|s| if modulated { &s.fm } else { &s.fc }.iter().copied())
        .collect();
    Ok(Samples::from_flat(dim, flat)?)
}

/// What a modulated rollout did beyond its logged steps.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunOutcome {
    /// Came to rest at the equilibrium.
    pub converged: bool,
    /// Came to rest elsewhere.
    pub stalled: bool,
    /// Generator evaluations, summed over the steps.
    pub evaluations: usize,
    /// Largest finite condition number of `J_ψ`.
    pub max_condition: f64,
}

/// The metrics of a logged pair (also what a reader of the MCAP log recomputes).
pub fn pair_metrics(
    demo: usize,
    base: &[LogStep],
    modulated: &[LogStep],
    stats: &RunOutcome,
    goal: &Vector<2>,
    ext: &Extent,
    config: &AvoidConfig,
) -> Result<PairMetrics> {
    let (b, m) = (trajectory(base)?, trajectory(modulated)?);
    let curvature = CurvatureConfig::default();
    let truth: Vec<f64> = modulated.iter().filter_map(|s| s.gamma_true).collect();
    let truth_base: Vec<f64> = base.iter().filter_map(|s| s.gamma_true).collect();
    let learned: Vec<f64> = modulated.iter().filter_map(|s| s.gamma).collect();
    let dmin = metrics::d_min(&truth)?;
    let distances = metrics::dtw_and_dtwd(b.states(), m.states())?;
    let last = modulated.last().context("empty rollout")?;
    let final_offset = (Vector::<2>::from_column_slice(&last.q) - goal).norm();
    let mut flags: BTreeMap<String, usize> = BTreeMap::new();
    let mut flagged = 0usize;
    for s in modulated {
        flagged += usize::from(!s.flags.is_empty());
        for f in &s.flags {
            *flags.entry(f.clone()).or_default() += 1;
        }
    }
    let top = |steps: &[LogStep], fm: bool| {
        steps
            .iter()
            .map(|s| {
                if fm { &s.fm } else { &s.fc }
                    .iter()
                    .map(|c| c * c)
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max)
    };
    Ok(PairMetrics {
        demo,
        max_speed_ratio: top(modulated, true) / top(base, false).max(f64::MIN_POSITIVE),
        dtwd: distances.dtwd,
        dtw: distances.dtw,
        rfc: metrics::rfc(&b, &m, &curvature)?,
        mj: metrics::mj(&b, &m)?,
        vm: metrics::vm(
            &velocities(modulated, false)?,
            &velocities(modulated, true)?,
        )?,
        dmin,
        dmin_learned: metrics::d_min(&learned)?,
        dmin_base: metrics::d_min(&truth_base)?,
        collision_free: dmin > 0.0,
        reached_goal: final_offset <= config.goal_tolerance * ext.size,
        final_offset,
        final_offset_rel: final_offset / ext.size,
        converged: stats.converged,
        stalled: stats.stalled,
        max_condition: stats.max_condition,
        steps: modulated.len(),
        steps_base: base.len(),
        flags,
        flagged_fraction: flagged as f64 / modulated.len().max(1) as f64,
        flow_evaluations: stats.evaluations as f64 / modulated.len().max(1) as f64,
    })
}

/// A point at `fraction` of the arc length of a demonstration (default obstacle placement).
pub fn point_along(trajectory: &Trajectory, fraction: f64) -> Result<[f64; 2]> {
    let s = trajectory.states();
    if s.len() < 2 || s.dim() != 2 {
        bail!("need a 2-D trajectory with at least two samples");
    }
    let total = metrics::path_length(s)?;
    let target = fraction.clamp(0.0, 1.0) * total;
    let mut run = 0.0;
    for k in 1..s.len() {
        let (a, b) = (s.get(k - 1), s.get(k));
        let seg = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        if run + seg >= target && seg > 0.0 {
            let u = (target - run) / seg;
            return Ok([a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]);
        }
        run += seg;
    }
    let l = s.get(s.len() - 1);
    Ok([l[0], l[1]])
}
