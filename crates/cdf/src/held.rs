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

use kinematics_panda::{ARM_JOINTS, Attached, LinkId, Panda, Poses};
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
        self.object_jet_posed(p, &self.panda.forward_kinematics(q))
    }

    /// [`Self::object_jet`] at the configuration whose link poses are `poses`.
    fn object_jet_posed(&self, p: &Point3<f64>, poses: &Poses) -> Option<CdfJet> {
        if !(self.lever.is_finite() && self.lever > 0.0) {
            return None;
        }
        let jet = self.object.jet(self.panda, poses, p)?;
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

/// The robot holding an object against a cloud, each part where it is cheap: the links by
/// the bare field at the cloud's point nearest the links (`links`, nearest point first),
/// the object by `d / L` over every point (one exact distance per point, then its joint
/// derivatives at the least); the smaller of the two.
pub struct HeldCloud<'a, F: PointConfigField + ?Sized> {
    /// The held field: its bare field, the object and its lever.
    pub held: &'a HeldByLever<'a, F>,
    /// The bare field at the point nearest the links (its cloud without the object's
    /// samples).
    pub links: crate::CdfNearestFirst<'a, F>,
    /// The cloud (base frame, finite).
    pub points: &'a [Point3<f64>],
}

impl<F: PointConfigField + ?Sized> HeldCloud<'_, F> {
    fn jet(&self, q: &Q, hessian: bool) -> CdfJet {
        use fields::ConfigDistanceField;
        let links = if hessian {
            let (distance, grad, hess) = self.links.distance_grad_hess_q(q);
            CdfJet {
                distance,
                grad,
                hess,
            }
        } else {
            let (distance, grad) = self.links.distance_and_grad_q(q);
            CdfJet {
                distance,
                grad,
                hess: M::zeros(),
            }
        };
        let held = self.held;
        let poses = held.panda.forward_kinematics(q);
        let frame = poses.get(held.object.link) * held.object.link_from_object;
        let least = self
            .points
            .iter()
            .map(|p| {
                let y = frame.inverse_transform_point(p);
                fields::DistanceField::distance(&*held.object.field, &y.coords)
            })
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(&b.1));
        // Signed: negative inside the object, whatever the bare field is.
        let object = least.and_then(|(k, _)| {
            let mut jet = held.object_jet_posed(&self.points[k], &poses)?;
            if !hessian {
                jet.hess = M::zeros();
            }
            Some(jet)
        });
        match object {
            Some(o) if o.distance < links.distance => o,
            _ => links,
        }
    }
}

impl<F: PointConfigField + ?Sized> fields::ConfigDistanceField<ARM_JOINTS> for HeldCloud<'_, F> {
    fn distance_grad_hess_q(&self, q: &Q) -> (f64, Q, M) {
        let jet = self.jet(q, true);
        (jet.distance, jet.grad, jet.hess)
    }

    fn distance_and_grad_q(&self, q: &Q) -> (f64, Q) {
        let jet = self.jet(q, false);
        (jet.distance, jet.grad)
    }
}
