//! The way point of a scripted reach between two skills of a chain (decision 0023, "The
//! reach's way point"): the straight joint-space line into a skill's start can pass closer
//! to the kitchen than any demonstration does, so the reach goes through a configuration of
//! the next skill's own way out of its start.

use anyhow::{Result, bail};
use kinematics_panda::Panda;
use scene::{PartRef, SkillScript};

use super::{Q, Stage};

/// The clearance (m) the reach's way point keeps from the kitchen: the stacks' clearance from
/// a skill's ends ([`PlacementConfig::clear_ends`](super::PlacementConfig)).
pub const VIA_CLEARANCE: f64 = 0.05;
/// The clearance (m) both straight lines of the reach keep: the way point's, beyond the
/// barrier's support ([`SUPPORT`](super::SUPPORT), 4.5 cm), so that in the kitchen alone the
/// avoidance leaves the reach as it is. (The demonstrations keep 2 cm, decision 0022; a line
/// 2.2 cm clear would run inside the support's taper.)
pub const LINE_CLEARANCE: f64 = 0.05;
/// The configurations at which a line's clearance is taken, its ends included.
pub const LINE_SAMPLES: usize = 100;

/// The script of a reach into the start of the skill of `next`, which starts holding the
/// part `grasped`: `next`'s kitchen, nothing held, and `grasped` still where it stands,
/// touched (the fingers close around it at the reach's end, so the truth leaves it out).
pub fn reach_script(next: &SkillScript, grasped: &PartRef) -> SkillScript {
    let mut script = next.clone();
    script.name = "REACH".into();
    script.held = None;
    script.removed.retain(|r| r != grasped);
    script.touches.push(grasped.clone());
    script
}

/// The least `Γ_true` of the robot on `stage` (without the parts it touches) along the straight
/// joint-space line from `a` to `b`, at `samples` evenly spaced configurations (at least 2),
/// the ends included.
pub fn line_clearance(panda: &Panda, stage: &Stage, a: &Q, b: &Q, samples: usize) -> f64 {
    let n = samples.max(2);
    (0..n)
        .map(|k| {
            let s = k as f64 / (n - 1) as f64;
            stage.clearance(panda, &(a + (b - a) * s))
        })
        .fold(f64::INFINITY, f64::min)
}

/// The way point of a reach from `from` into the start of `way_out` (the next skill's first
/// demonstration, which leaves that start): the first of its configurations that is
/// [`VIA_CLEARANCE`] from `stage`'s kitchen and from which both straight lines, from `from` to
/// it and from it to `way_out[0]`, keep [`LINE_CLEARANCE`] at [`LINE_SAMPLES`] configurations
/// each. Its index in `way_out` comes with it. An error when no configuration qualifies or
/// `way_out` is empty.
pub fn reach_via(panda: &Panda, stage: &Stage, from: &Q, way_out: &[Q]) -> Result<(usize, Q)> {
    let Some(start) = way_out.first() else {
        bail!("the reach's way out has no configurations");
    };
    for (k, q) in way_out.iter().enumerate() {
        if stage.clearance(panda, q) < VIA_CLEARANCE {
            continue;
        }
        let clear = |a: &Q, b: &Q| line_clearance(panda, stage, a, b, LINE_SAMPLES);
        if clear(from, q) >= LINE_CLEARANCE && clear(q, start) >= LINE_CLEARANCE {
            return Ok((k, *q));
        }
    }
    bail!(
        "no configuration of the reach's way out is {VIA_CLEARANCE} m from the kitchen with \
         both lines {LINE_CLEARANCE} m clear"
    )
}
