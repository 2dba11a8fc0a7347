//! The robot field's answer to points beyond [`QUERY_RANGE`](super::QUERY_RANGE): a rigorous,
//! finite lower bound with the exact derivatives of that bound (decision 0010, "Far points").

use fields::{Matrix, Vector, length_and_unit};
use nalgebra::{Point3, Vector3};

use super::{RdfJet, RdfQuery, RobotSdf};
use crate::robot::{ARM_JOINTS, LinkId, Panda, Poses};

/// A ball in the base frame that bounds one part of the robot from below:
/// `Γ_part(x) ≥ ‖x − centre‖ − radius + floor`.
struct Ball {
    centre: Point3<f64>,
    radius: f64,
    floor: f64,
    link: LinkId,
    attached: Option<usize>,
}

impl RobotSdf {
    /// Every part's ball at the configuration of `poses`: each link's box sphere with its
    /// field's floor, and each attached object's stated ball about its origin (floor 0: the
    /// object lies in the ball and its field is a distance).
    fn balls<'a>(&'a self, poses: &'a Poses) -> impl Iterator<Item = Ball> + 'a {
        let links = self
            .spheres(poses)
            .into_iter()
            .zip(&self.links)
            .map(|(s, l)| Ball {
                centre: s.centre,
                radius: s.radius,
                floor: s.floor,
                link: l.link,
                attached: None,
            });
        let objects = self.attached.iter().enumerate().map(|(k, a)| Ball {
            centre: poses.get(a.link) * a.link_from_object * Point3::origin(),
            radius: a.radius,
            floor: 0.0,
            link: a.link,
            attached: Some(k),
        });
        links.take(self.links.len()).chain(objects)
    }

    /// The far answer at a finite `x`: `β(x, q) = min_parts ‖x − c(q)‖ − r + floor`, a lower
    /// bound of `Γ_R` that is finite for every finite `x`, with its exact derivatives. With
    /// `ρ = ‖x − c‖`, `g = (x − c)/ρ` and `v_i = z_i × (c − o_i)` for the joints that move the
    /// part (`∂c/∂q_i = v_i`): `∇_x β = g`, `∂β/∂q_i = −g · v_i` (written without `x`, so no
    /// digits cancel far away) and `∂²β/∂q_i∂q_j = v_iᵀ (I − g gᵀ) v_j / ρ − g · (z_a × v_b)`
    /// with `a = min(i, j)`, `b = max(i, j)` (`∂v_i/∂q_j` is `z_j × v_i` for `j < i` and
    /// `z_i × v_j` otherwise).
    pub(super) fn far(&self, panda: &Panda, poses: &Poses, x: &Point3<f64>) -> RdfJet {
        let mut best: Option<(f64, Ball, f64, Vector3<f64>)> = None;
        for ball in self.balls(poses) {
            let (rho, g) = length_and_unit(&(x - ball.centre));
            let value = rho - ball.radius + ball.floor;
            if best.as_ref().is_none_or(|b| value < b.0) {
                best = Some((value, ball, rho, g));
            }
        }
        let (distance, ball, rho, g) = best.expect("a robot field has at least one link");
        let mut v = [Vector3::zeros(); ARM_JOINTS];
        let mut z = [Vector3::zeros(); ARM_JOINTS];
        let mut grad_q = Vector::<ARM_JOINTS>::zeros();
        for i in 0..ARM_JOINTS {
            if panda.moves(i, ball.link) {
                z[i] = poses.joint_axis(i);
                v[i] = z[i].cross(&(ball.centre - poses.joint_anchor(i)));
                grad_q[i] = -g.dot(&v[i]);
            }
        }
        let mut hess_q = Matrix::<ARM_JOINTS>::zeros();
        for i in 0..ARM_JOINTS {
            for j in 0..ARM_JOINTS {
                let (a, b) = (i.min(j), i.max(j));
                let bend = if rho > 0.0 {
                    (v[i].dot(&v[j]) - g.dot(&v[i]) * g.dot(&v[j])) / rho
                } else {
                    0.0
                };
                hess_q[(i, j)] = bend - g.dot(&z[a].cross(&v[b]));
            }
        }
        RdfJet {
            query: RdfQuery {
                distance,
                link: ball.link,
                attached: ball.attached,
                grad_x: g,
                grad_q,
            },
            hess_q: (hess_q + hess_q.transpose()) * 0.5,
        }
    }
}
