//! Touching configurations: the exact distance from a point to one piece of the robot, its
//! gradient in the joints, and the projection of a configuration onto the set where it is 0.

use fields::Vector;
use kinematics_panda::{ARM_JOINTS, LinkId, Panda, RobotHulls};
use nalgebra::Point3;

type Q = Vector<ARM_JOINTS>;

/// A piece of the robot that can touch a point: its index among a `PosedRobot`'s pieces,
/// the link that carries it, and how many arm joints move it (always the first ones: the arm
/// is a chain).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Contact {
    /// Index in `PosedRobot::piece` order (the link hulls, then the held objects).
    pub piece: usize,
    /// The carrying link.
    pub link: LinkId,
    /// The number of arm joints that move it: the prefix `q[0..joints]`.
    pub joints: usize,
}

/// Every piece of `hulls` that some arm joint moves (the base is left out: no configuration
/// moves it, so a point on it touches the robot at every configuration).
pub fn contacts(panda: &Panda, hulls: &RobotHulls) -> Vec<Contact> {
    piece_links(hulls)
        .enumerate()
        .filter_map(|(piece, link)| {
            let joints = prefix_length(panda, link);
            (joints > 0).then_some(Contact {
                piece,
                link,
                joints,
            })
        })
        .collect()
}

/// The link carrying each piece, in `PosedRobot` order (the link hulls, then the held
/// objects).
pub(crate) fn piece_links(hulls: &RobotHulls) -> impl Iterator<Item = LinkId> + '_ {
    let links = hulls.links().iter().map(|(l, _)| *l);
    links.chain(hulls.held().iter().map(|h| h.link))
}

/// How many arm joints move `link` (always the first ones: the arm is a chain).
pub(crate) fn prefix_length(panda: &Panda, link: LinkId) -> usize {
    (0..ARM_JOINTS).filter(|i| panda.moves(*i, link)).count()
}

/// The signed distance (m) from `p` to the contact's piece at the robot's pose, and its
/// gradient in the joints, `∂d/∂q = −J_cᵀ n`: `c` is the piece's point nearest `p`, carried
/// by the link, and `n = ∇_p d`. `None` where the gradient is not defined (`p` on the
/// surface).
pub fn piece_distance(
    panda: &Panda,
    hulls: &RobotHulls,
    poses: &kinematics_panda::Poses,
    contact: &Contact,
    p: &Point3<f64>,
) -> (f64, Option<Q>) {
    let pose = hulls.piece_pose(contact.piece, poses);
    let (d, c) = hulls.piece_point_distance(contact.piece, &pose, p);
    if d == 0.0 || !d.is_finite() {
        return (d, None);
    }
    let n = (p - c) / d;
    let j = panda.point_jacobian(poses, contact.link, &c);
    let grad = -(j.fixed_rows::<3>(0).transpose() * n);
    (d, Some(grad))
}

/// Newton's steps on the scalar constraint `d(q) = 0` from `q0`, each the shortest change of
/// the prefix that zeroes the linearised distance (`−d ∇d / |∇d|²`, at most `max_step` rad),
/// kept within `panda`'s limits; the configuration once `|d| ≤ tolerance` (m), or `None` when
/// `iterations` steps do not get there. The joints beyond the prefix keep `q0`'s values.
#[allow(clippy::too_many_arguments)]
pub fn project_to_touching(
    panda: &Panda,
    hulls: &RobotHulls,
    contact: &Contact,
    p: &Point3<f64>,
    q0: &Q,
    tolerance: f64,
    iterations: usize,
    max_step: f64,
) -> Option<Q> {
    let limits = panda.limits();
    let mut q = *q0;
    for i in 0..ARM_JOINTS {
        q[i] = q[i].clamp(limits[i][0], limits[i][1]);
    }
    for _ in 0..=iterations {
        let poses = panda.forward_kinematics(&q);
        let (d, grad) = piece_distance(panda, hulls, &poses, contact, p);
        if d.abs() <= tolerance {
            return Some(q);
        }
        let g = grad?;
        let gg = g.norm_squared();
        if gg < 1e-12 {
            return None;
        }
        let mut step = g * (-d / gg);
        let norm = step.norm();
        if norm > max_step {
            step *= max_step / norm;
        }
        for i in 0..contact.joints {
            q[i] = (q[i] + step[i]).clamp(limits[i][0], limits[i][1]);
        }
    }
    None
}

/// The reference the field is measured against: the shortest change of `q`'s prefixes that
/// makes some piece touch `p`, found by projecting `q` itself and `starts` seeded
/// perturbations of it (up to `spread` rad per joint) onto each piece's touching set, and
/// keeping the nearest result. An upper bound on the true distance, tight when one start
/// falls near the nearest touching configuration. `None` when no projection arrives.
#[allow(clippy::too_many_arguments)]
pub fn reference_distance(
    panda: &Panda,
    hulls: &RobotHulls,
    p: &Point3<f64>,
    q: &Q,
    starts: usize,
    spread: f64,
    seed: u64,
) -> Option<(f64, Q)> {
    use rand::{Rng, SeedableRng};
    let limits = panda.limits();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut best: Option<(f64, Q)> = None;
    for contact in contacts(panda, hulls) {
        for s in 0..=starts {
            let mut q0 = *q;
            if s > 0 {
                for i in 0..contact.joints {
                    let [lo, hi] = limits[i];
                    q0[i] = (q[i] + rng.random_range(-spread..spread)).clamp(lo, hi);
                }
            }
            let Some(t) = project_to_touching(panda, hulls, &contact, p, &q0, 1e-5, 60, 0.2) else {
                continue;
            };
            let d = (t - q).rows(0, contact.joints).norm();
            if best.is_none_or(|b| d < b.0) {
                best = Some((d, t));
            }
        }
    }
    best
}
