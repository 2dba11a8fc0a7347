//! Inverse kinematics by damped least squares: a link frame (e.g. `panda_hand_tcp`) to a
//! target pose within the joint limits, with a null-space pull towards a rest posture that
//! keeps solutions on one branch.

use nalgebra::{Matrix3, Matrix6, Rotation3, UnitQuaternion, Vector3, Vector6};

use fields::{Matrix, Vector};

use crate::error::PandaError;
use crate::robot::{ARM_JOINTS, LinkId, Panda, Pose};

/// Settings of [`Panda::inverse_kinematics`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkConfig {
    /// Damping `λ` of `Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e` far from the target; it falls in proportion
    /// to the error below 10 cm (or 0.1 rad).
    pub damping: f64,
    /// Gain of the pull towards the rest posture in the Jacobian's null space.
    pub posture_gain: f64,
    /// The rest posture (the "ready" pose by default).
    pub rest: [f64; ARM_JOINTS],
    /// Joint values stay this far inside the limits (rad).
    pub limit_margin: f64,
    /// Largest joint step per iteration (rad).
    pub max_step: f64,
    /// Iterations before giving up.
    pub max_iterations: usize,
    /// Converged below this position error (m) ...
    pub position_tolerance: f64,
    /// ... and this orientation error (rad).
    pub angle_tolerance: f64,
}

impl Default for IkConfig {
    /// `λ = 0.05`, posture gain 0.1 towards the ready pose, 0.05 rad from the limits, steps
    /// of at most 0.2 rad, 500 iterations, 0.1 mm and 0.1 mrad.
    fn default() -> Self {
        Self {
            damping: 0.05,
            posture_gain: 0.1,
            rest: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
            limit_margin: 0.05,
            max_step: 0.2,
            max_iterations: 500,
            position_tolerance: 1e-4,
            angle_tolerance: 1e-4,
        }
    }
}

/// A solution of [`Panda::inverse_kinematics`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// The configuration.
    pub q: Vector<ARM_JOINTS>,
    /// Remaining position error (m).
    pub position_error: f64,
    /// Remaining orientation error (rad).
    pub angle_error: f64,
    /// Iterations taken.
    pub iterations: usize,
}

/// The pose error `[p* − p; θ u]` with `θ u` the rotation vector of `R* Rᵀ` (base frame).
fn pose_error(target: &Pose, current: &Pose) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

impl Panda {
    /// A configuration that puts `link`'s frame at `target` (base frame), from the start `q0`:
    /// damped least squares with a pull towards `config.rest` in the Jacobian's null space,
    /// each step scaled to at most `config.max_step` and the configuration kept
    /// `config.limit_margin` inside the limits. Fails with [`PandaError::Unreachable`] when
    /// the error does not fall below the tolerances (the target is out of reach, or only
    /// reachable from another start).
    pub fn inverse_kinematics(
        &self,
        link: LinkId,
        target: &Pose,
        q0: &Vector<ARM_JOINTS>,
        config: &IkConfig,
    ) -> Result<IkSolution, PandaError> {
        let finite_target = target.translation.vector.iter().all(|v| v.is_finite())
            && target.rotation.coords.iter().all(|v| v.is_finite());
        if !finite_target || !q0.iter().all(|v| v.is_finite()) {
            return Err(PandaError::Unreachable(
                "the target or the start is not finite".into(),
            ));
        }
        let limits = self.limits();
        let clamp = |q: &mut Vector<ARM_JOINTS>| {
            for (i, [lo, hi]) in limits.iter().enumerate() {
                q[i] = q[i].clamp(lo + config.limit_margin, hi - config.limit_margin);
            }
        };
        let rest = Vector::<ARM_JOINTS>::from_column_slice(&config.rest);
        let mut q = *q0;
        clamp(&mut q);
        let (mut ep, mut ea) = (f64::INFINITY, f64::INFINITY);
        for it in 0..=config.max_iterations {
            let poses = self.forward_kinematics(&q);
            let e = pose_error(target, poses.get(link));
            ep = e.fixed_rows::<3>(0).norm();
            ea = e.fixed_rows::<3>(3).norm();
            if ep < config.position_tolerance && ea < config.angle_tolerance {
                return Ok(IkSolution {
                    q,
                    position_error: ep,
                    angle_error: ea,
                    iterations: it,
                });
            }
            if it == config.max_iterations {
                break;
            }
            let j = self.jacobian(&poses, link);
            // The damping fades as the error does (full at 10 cm or 0.1 rad), so the posture
            // pull, exactly null only without damping, cannot hold the pose off the target.
            let lambda = config.damping * (10.0 * ep.max(ea)).min(1.0);
            let jjt = j * j.transpose() + Matrix6::identity() * lambda.powi(2);
            let Some(inv) = jjt.try_inverse() else {
                break;
            };
            let pinv = j.transpose() * inv;
            let null = Matrix::<ARM_JOINTS>::identity() - pinv * j;
            let mut dq = pinv * e + null * (config.posture_gain * (rest - q));
            let largest = dq.amax();
            if largest > config.max_step {
                dq *= config.max_step / largest;
            }
            q += dq;
            clamp(&mut q);
        }
        Err(PandaError::Unreachable(format!(
            "no configuration within the limits reaches the target: {:.1} mm and {:.2}° off after {} iterations",
            1e3 * ep,
            ea.to_degrees(),
            config.max_iterations
        )))
    }
}

/// The rotation taking a frame's z axis (the gripper's approach) to `approach` and its x axis
/// as near as possible to `x_hint` (base frame); `None` if they are parallel or zero.
pub fn orientation(approach: &Vector3<f64>, x_hint: &Vector3<f64>) -> Option<UnitQuaternion<f64>> {
    let z = approach.try_normalize(1e-12)?;
    let x = (x_hint - z * z.dot(x_hint)).try_normalize(1e-9)?;
    let y = z.cross(&x);
    let m = Matrix3::from_columns(&[x, y, z]);
    Some(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(m),
    ))
}
