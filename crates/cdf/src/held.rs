//! A held object in configuration space by its exact distance over a bound of its lever arms
//! (`docs/decisions/0023-dishwasher-execution.md`, "The held object by its lever arms").
//!
//! A piece moved by all seven joints, such as a plate in the hand, touches a point on a 6-D
//! set of configurations: seeded starts projected onto it cover it too sparsely for the
//! nearest stored configuration to be near (measured: +0.3 to +0.6 rad at points inside the
//! held plate). Its exact distance `d(p, q)` in metres changes at most by `L |δq|` when `q`
//! moves by `δq`, if every point of the object moves at most `L` metres per radian: `d / L`
//! is then a lower bound of the joint-space distance to the touching set, exact in its
//! derivatives and signed.

use kinematics_panda::{ARM_JOINTS, Attached, LinkId, Panda};
use nalgebra::{Matrix3, Point3};

use crate::error::CdfError;
use crate::field::{CdfJet, M, PointConfigField, Q};

/// The robot holding an object: the bare robot's field for its links, and for the object its
/// exact distance divided by `lever` (m/rad), the smaller of the two.
pub struct HeldByLever<'a, F: PointConfigField + ?Sized> {
    /// The bare robot's configuration-space field.
    pub bare: &'a F,
    /// The robot.
    pub panda: &'a Panda,
    /// The object, with its exact field, on its link.
    pub object: &'a Attached,
    /// The bound of the object's lever arms (m/rad, [`lever_bound`]).
    pub lever: f64,
}

impl<F: PointConfigField + ?Sized> HeldByLever<'_, F> {
    /// The object's term alone: `d / L` with `∇_q d / L` and `∇²_q d / L`; `None` at a
    /// non-finite point or with a lever that is not positive and finite.
    pub fn object_jet(&self, p: &Point3<f64>, q: &Q) -> Option<CdfJet> {
        if !(self.lever.is_finite() && self.lever > 0.0) {
            return None;
        }
        let poses = self.panda.forward_kinematics(q);
        let jet = self.object.jet(self.panda, &poses, p)?;
        let s = 1.0 / self.lever;
        Some(CdfJet {
            distance: jet.query.distance * s,
            grad: jet.query.grad_q * s,
            hess: jet.hess_q * s,
        })
    }
}

impl<F: PointConfigField + ?Sized> PointConfigField for HeldByLever<'_, F> {
    fn is_signed(&self) -> bool {
        self.bare.is_signed()
    }

    fn jet(&self, p: &Point3<f64>, q: &Q, hessian: bool) -> Result<CdfJet, CdfError> {
        let bare = self.bare.jet(p, q, hessian)?;
        let Some(mut object) = self.object_jet(p, q) else {
            return Ok(bare);
        };
        // An unsigned field's caller signs it by the hulls: the object's term is unsigned too.
        if !self.bare.is_signed() && object.distance < 0.0 {
            object = object.negated();
        }
        if !hessian {
            object.hess = M::zeros();
        }
        Ok(if object.distance < bare.distance {
            object
        } else {
            bare
        })
    }
}

/// The largest speed (m/rad) at which the joints move a point of `points` (in the frame of
/// `link`) at any of `configurations`: the largest singular value of the point's 3 × 7
/// Jacobian (columns `z_i × (x − o_i)` for the joints that move `link`). 0 without points or
/// configurations.
pub fn lever_bound(
    panda: &Panda,
    link: LinkId,
    points: &[Point3<f64>],
    configurations: &[Q],
) -> f64 {
    let mut worst: f64 = 0.0;
    for q in configurations {
        let poses = panda.forward_kinematics(q);
        let frame = poses.get(link);
        for p in points {
            let x = frame.transform_point(p);
            // J Jᵀ (3 × 3): its largest eigenvalue is the squared largest singular value.
            let mut jjt = Matrix3::zeros();
            for i in 0..ARM_JOINTS {
                if panda.moves(i, link) {
                    let c = poses.joint_axis(i).cross(&(x - poses.joint_anchor(i)));
                    jjt += c * c.transpose();
                }
            }
            let top = jjt.symmetric_eigenvalues().max();
            worst = worst.max(top.max(0.0).sqrt());
        }
    }
    worst
}
