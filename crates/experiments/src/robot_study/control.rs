//! The loop's control step (the skill alone, or bent by a method over a distance) and the
//! measures of a pose and a joint path the rollouts are scored with.

use diffeo_flow::{Change, ControllerConfig, ModulatedSkill, SdfFlow, Transformed};
use fields::VectorField;
use kinematics_panda::{ARM_JOINTS, Panda, Pose};

use super::{Method, Q, Sample, Solver};

/// One Euler step of the skill alone: the next state, `Γ = ∞` and no flags.
pub(super) fn skill_step<F: VectorField<ARM_JOINTS> + ?Sized>(
    skill: &F,
    config: &ControllerConfig,
    y: &Q,
) -> Result<(Q, f64, diffeo_flow::Flags), fields::FieldError> {
    let v = skill.velocity(y)?;
    Ok((
        y + v * config.dt,
        f64::INFINITY,
        diffeo_flow::Flags::default(),
    ))
}

/// One execution step of the skill bent by `method` over `distance`: the next state, `Γ`
/// and the flags.
pub(super) fn avoiding_step<
    F: VectorField<ARM_JOINTS> + ?Sized,
    B: diffeo_flow::Barrier<ARM_JOINTS> + Copy,
>(
    skill: &F,
    distance: &dyn fields::ConfigDistanceField<ARM_JOINTS>,
    barrier: B,
    method: Method,
    solver: Solver,
    config: &ControllerConfig,
    y: &Q,
) -> Result<(Q, f64, diffeo_flow::Flags), fields::FieldError> {
    let flow = SdfFlow::new(distance, barrier, solver.flow());
    let transformed = |variant| Transformed {
        base: skill,
        flow,
        variant,
        friction: None,
    };
    let step = match method {
        Method::Skill => return skill_step(skill, config, y),
        Method::Sdc => diffeo_flow::execute(&transformed(Change::Sdc), config, y)?,
        Method::Sddc => diffeo_flow::execute(&transformed(Change::Sddc), config, y)?,
        Method::Mm => diffeo_flow::execute(
            &ModulatedSkill {
                base: skill,
                modulation: baselines::ModulationMatrix::new(distance),
                distance,
            },
            config,
            y,
        )?,
        Method::Arpf => diffeo_flow::execute(
            &ModulatedSkill {
                base: skill,
                modulation: baselines::Arpf {
                    t_safe: barrier.safety_distance(),
                    ..baselines::Arpf::new(distance)
                },
                distance,
            },
            config,
            y,
        )?,
        Method::Dt => diffeo_flow::execute(
            &baselines::NaturalGradientDt {
                base: skill,
                map: flow,
            },
            config,
            y,
        )?,
    };
    Ok((step.next, step.gamma, step.flags))
}

/// The distance (m) and angle (rad) between two poses.
pub fn pose_error(a: &Pose, b: &Pose) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        a.rotation.angle_to(&b.rotation),
    )
}

/// The samples with a joint beyond its position limits, and those with a joint faster than
/// its URDF velocity limit.
pub fn violations(panda: &Panda, samples: &[Sample]) -> (usize, usize) {
    let (limits, speeds) = (panda.limits(), panda.velocity_limits());
    let mut out = (0, 0);
    for s in samples {
        let beyond = (0..ARM_JOINTS).any(|i| s.q[i] < limits[i][0] || s.q[i] > limits[i][1]);
        let fast = (0..ARM_JOINTS).any(|i| s.qd[i].abs() > speeds[i]);
        out.0 += usize::from(beyond);
        out.1 += usize::from(fast);
    }
    out
}
