//! Perturbation recovery (Fig. 12 and 15): a rollout pushed during its motion against the
//! same rollout unpushed. The distance between them over time shows whether the executed
//! system forgets the push, and its log-slope is the contraction rate actually measured, to set
//! beside the rate the skill claims.

use anyhow::{Context, Result, bail};
use kinematics_panda::{ARM_JOINTS, Panda};
use serde::{Deserialize, Serialize};

use super::{PERIOD, Q, Rollout, Sample, TRACKER_SAMPLES};

/// A push of the arm during a rollout (an external disturbance): the measured state jumps,
/// its velocity is kept.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Push {
    /// When (s); applied at the start of the cycle that holds it.
    pub at: f64,
    /// What.
    pub kind: PushKind,
}

/// What a push does.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PushKind {
    /// One joint turned by `rad`.
    Joint {
        /// The joint (0-based).
        joint: usize,
        /// By how much (rad).
        rad: f64,
    },
    /// The TCP moved by `offset` (m, base frame), its orientation kept: the joints move by the
    /// damped least-squares step of the TCP's frame Jacobian.
    Tcp {
        /// The displacement.
        offset: [f64; 3],
    },
}

impl Push {
    /// The joints after the push from `q`.
    pub fn apply(&self, panda: &Panda, q: &Q) -> Result<Q> {
        Ok(match self.kind {
            PushKind::Joint { joint, rad } => {
                if joint >= ARM_JOINTS {
                    bail!("a push of joint {joint}: the arm has {ARM_JOINTS}");
                }
                let mut out = *q;
                out[joint] += rad;
                out
            }
            PushKind::Tcp { offset } => {
                let tcp = panda.link("panda_hand_tcp")?;
                let poses = panda.forward_kinematics(q);
                // Damped least squares, a few steps so the TCP lands where pushed.
                let target = poses.get(tcp).translation.vector + nalgebra::Vector3::from(offset);
                let rotation = poses.get(tcp).rotation;
                let mut out = *q;
                for _ in 0..20 {
                    let p = panda.forward_kinematics(&out);
                    let at = p.get(tcp);
                    let mut e = nalgebra::SVector::<f64, 6>::zeros();
                    e.fixed_rows_mut::<3>(0)
                        .copy_from(&(target - at.translation.vector));
                    e.fixed_rows_mut::<3>(3)
                        .copy_from(&(rotation * at.rotation.inverse()).scaled_axis());
                    if e.norm() < 1e-9 {
                        break;
                    }
                    let jk = panda.jacobian(&p, tcp);
                    let jjt =
                        jk * jk.transpose() + nalgebra::SMatrix::<f64, 6, 6>::identity() * 1e-6;
                    let step = jk.transpose()
                        * jjt
                            .cholesky()
                            .context("the push's damped least squares")?
                            .solve(&e);
                    out += step;
                }
                out
            }
        })
    }
}

/// What one push did and how the rollout recovered from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recovery {
    /// The push.
    pub push: Push,
    /// The joint-space distance (rad) to the unpushed rollout just after the push.
    pub joint_distance: f64,
    /// The TCP's distance (m) from the unpushed rollout's just after the push.
    pub tcp_distance: f64,
    /// The window the rate was fitted over (s): from one period after the push to the next
    /// push or the end, while the distance is above 1e-6 rad.
    pub window: [f64; 2],
    /// Minus the least-squares slope of `ln` of the joint-space distance over the window
    /// (1/s): the measured contraction rate; `None` with fewer than 3 samples.
    pub measured_rate: Option<f64>,
    /// How long after the push (s) the TCP came back within 1 cm of the unpushed rollout's for
    /// good (within the window); `None` if it did not.
    pub back_within_1cm_s: Option<f64>,
    /// The smallest `Γ_true` (m) from the push to the window's end.
    pub d_min_true: f64,
}

/// One time step of the comparison, for the figure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SeriesPoint {
    /// Time (s).
    pub t: f64,
    /// Joint-space distance to the unpushed rollout (rad).
    pub joint_distance: f64,
    /// TCP distance (m).
    pub tcp_distance: f64,
    /// The pushed rollout's TCP speed (m/s).
    pub tcp_speed: f64,
    /// Its angular speed (rad/s).
    pub angular_speed: f64,
}

/// The sample of `r` at step `i` (100 Hz from 0), its last one once it has ended.
fn at(r: &Rollout, i: usize) -> &Sample {
    &r.samples[i.min(r.samples.len() - 1)]
}

/// Compares `pushed` (with `pushes`) against `base`, both sampled from 0 at the tracker's
/// rate: the series and one recovery per push.
pub fn compare(
    panda: &Panda,
    base: &Rollout,
    pushed: &Rollout,
    pushes: &[Push],
) -> Result<(Vec<SeriesPoint>, Vec<Recovery>)> {
    anyhow::ensure!(
        !base.samples.is_empty() && !pushed.samples.is_empty(),
        "a rollout without samples"
    );
    let tcp = panda.link("panda_hand_tcp")?;
    let dt = PERIOD / TRACKER_SAMPLES as f64;
    let n = base.samples.len().max(pushed.samples.len());
    let series: Vec<SeriesPoint> = (0..n)
        .map(|i| {
            let (a, b) = (at(base, i), at(pushed, i));
            let (qa, qb) = (Q::from(a.q), Q::from(b.q));
            let (pa, pb) = (panda.forward_kinematics(&qa), panda.forward_kinematics(&qb));
            // The speed is the pushed arm's own (zero once it has ended).
            let qd = if i < pushed.samples.len() {
                Q::from(b.qd)
            } else {
                Q::zeros()
            };
            let twist = panda.jacobian(&pb, tcp) * qd;
            SeriesPoint {
                t: i as f64 * dt,
                joint_distance: (qa - qb).norm(),
                tcp_distance: (pa.get(tcp).translation.vector - pb.get(tcp).translation.vector)
                    .norm(),
                tcp_speed: twist.fixed_rows::<3>(0).norm(),
                angular_speed: twist.fixed_rows::<3>(3).norm(),
            }
        })
        .collect();
    let end = series.last().map_or(0.0, |s| s.t);
    let mut recoveries = Vec::with_capacity(pushes.len());
    for (k, push) in pushes.iter().enumerate() {
        // The push lands at the start of its cycle.
        let landed = (push.at / PERIOD).floor() * PERIOD;
        let next = pushes
            .get(k + 1)
            .map_or(end, |p| (p.at / PERIOD).floor() * PERIOD);
        let first = (landed / dt).round() as usize + 1;
        let after = series.get(first).copied();
        let window = [landed + PERIOD, next];
        let fit: Vec<(f64, f64)> = series
            .iter()
            .filter(|s| s.t >= window[0] && s.t <= window[1] && s.joint_distance > 1e-6)
            .map(|s| (s.t, s.joint_distance.ln()))
            .collect();
        let measured_rate = (fit.len() >= 3).then(|| -slope(&fit));
        let inside: Vec<&SeriesPoint> = series
            .iter()
            .filter(|s| s.t > landed && s.t <= next)
            .collect();
        let back_within_1cm_s = inside
            .iter()
            .rposition(|s| s.tcp_distance >= 0.01)
            .map_or(inside.first().map(|s| s.t - landed), |j| {
                inside.get(j + 1).map(|s| s.t - landed)
            });
        let d_min_true = (first..n)
            .take_while(|&i| (i as f64) * dt <= next)
            .map(|i| at(pushed, i).gamma_true)
            .fold(f64::INFINITY, f64::min);
        recoveries.push(Recovery {
            push: *push,
            joint_distance: after.map_or(f64::NAN, |s| s.joint_distance),
            tcp_distance: after.map_or(f64::NAN, |s| s.tcp_distance),
            window,
            measured_rate,
            back_within_1cm_s,
            d_min_true,
        });
    }
    Ok((series, recoveries))
}

/// The least-squares slope of `points` `(x, y)`.
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (mx, my) = (
        points.iter().map(|p| p.0).sum::<f64>() / n,
        points.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    sxy / sxx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_slope_of_an_exponential_is_its_rate() {
        let pts: Vec<(f64, f64)> = (0..50)
            .map(|i| {
                let t = i as f64 * 0.01;
                (t, (0.3 * (-2.5 * t).exp()).ln())
            })
            .collect();
        assert!((slope(&pts) + 2.5).abs() < 1e-12);
    }
}
