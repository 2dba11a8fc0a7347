//! The execution step of every method: the controller of a scenario, one step of SDC, SDDC,
//! DT, MM or ARPF with its fallbacks, and the methods as plain vector fields (for the audit).

use super::*;

/// The controller of a scenario: the demonstrations' sample interval as its period, the
/// scenario's speed limit in scene units.
pub fn scenario_controller<'a>(
    shape: &Shape,
    field: ScenarioField<'a>,
    config: &AvoidConfig,
    frame: &SceneFrame,
) -> Controller<2, InScene<'a>, PointRobot<SceneDistance<'a>>, ScenarioBarrier<'a>> {
    Controller {
        field,
        config: ControllerConfig {
            dt: shape.dt,
            speed_limit: config
                .speed_limit_factor
                .map(|f| f * mean_demo_speed(shape) / frame.scale),
            ..ControllerConfig::default()
        },
    }
}

/// One control step of the scenario's method: the SDT controller for SDC/SDDC; for the
/// baselines one explicit Euler step of their field with the same defined fallbacks (inside the
/// margin: out along `∇Γ` at the skill's speed; a flow that reaches the barrier: Convex; no
/// usable solve: the skill minus its approach).
pub fn method_step(
    controller: &Controller<2, InScene<'_>, PointRobot<SceneDistance<'_>>, ScenarioBarrier<'_>>,
    config: &AvoidConfig,
    z: &Vector<2>,
) -> Result<Step<2>, FieldError> {
    let field = &controller.field;
    let dt = controller.config.dt;
    let mut extra = Flags::default();
    let pure = MethodField {
        field,
        method: config.method,
        t_safe: config.t_save,
    };
    if matches!(config.method, Method::Sdc | Method::Sddc) {
        return controller.step(z);
    }
    // The skill at the state, for the log and the fallbacks, evaluated once: the method reads
    // it from here too.
    let known = fields::KnownAt::new(field.base, *z)?;
    let base = known.value;
    let result = match config.method {
        Method::Dt => match pure.velocity_over(known, z) {
            Err(FieldError::BarrierReached { .. }) => {
                extra = Flags::FLOW_REACHED_BARRIER;
                let mut convex = field.flow.by_ref();
                convex.solver = FlowSolver::Convex;
                NaturalGradientDt {
                    base: known,
                    flow: convex,
                }
                .velocity(z)
            }
            other => other,
        },
        _ => pure.velocity_over(known, z),
    };
    let (gamma, g) = fields::ConfigDistanceField::distance_and_grad_q(&field.flow.distance, z);
    let n = if g.norm() > 1e-12 {
        g / g.norm()
    } else {
        Vector::<2>::zeros()
    };
    let (velocity, flags) = match result {
        Ok(v) => (v, extra),
        Err(FieldError::InsideObstacle { .. } | FieldError::BarrierReached { .. }) => {
            (out_along_normal(base, n), extra.with(Flags::INSIDE_BARRIER))
        }
        Err(FieldError::Singular { .. } | FieldError::NonFiniteOutput { .. }) => (
            away_from_obstacle(base, n),
            extra.with(Flags::ILL_CONDITIONED),
        ),
        Err(e) => return Err(e),
    };
    let step = Step {
        next: z + dt * velocity,
        velocity,
        base_velocity: base,
        gamma,
        barrier: 0.0,
        flow_evaluations: 0,
        condition: f64::INFINITY,
        flags,
    };
    Ok(controller.limit_speed(z, step))
}

/// The modulated field of a scenario's method as a plain vector field: no execution
/// fallbacks (a point where the method is undefined is an error, not a fallback velocity).
pub struct MethodField<'a, 'b> {
    /// The scenario's field (skill, distance, flow).
    pub field: &'b ScenarioField<'a>,
    /// The method.
    pub method: Method,
    /// ARPF's safety distance (the scenario's `t_save`).
    pub t_safe: f64,
}

impl VectorField<2> for MethodField<'_, '_> {
    fn velocity(&self, z: &Vector<2>) -> Result<Vector<2>, FieldError> {
        self.velocity_over(self.field.base, z)
    }
}

impl MethodField<'_, '_> {
    /// The method's velocity at `z` over `base` in place of the scenario's skill (the same
    /// skill with its velocity at `z` already known, [`fields::KnownAt`]).
    pub(crate) fn velocity_over<B: VectorField<2> + Copy>(
        &self,
        base: B,
        z: &Vector<2>,
    ) -> Result<Vector<2>, FieldError> {
        let f = self.field;
        match self.method {
            Method::Sdc | Method::Sddc => f.velocity(z),
            // One obstacle: the modulation matrix; several: the weighted product of theirs
            // (the union's minimum would hand the modulation a kinked distance).
            Method::Mm => match f.flow.distance.0.parts() {
                [_] => ModulationMatrix::new(base, &f.flow.distance).velocity(z),
                parts => {
                    MultiModulation::new(base, parts.iter().map(PointRobot).collect()).velocity(z)
                }
            },
            Method::Arpf => Arpf {
                t_safe: self.t_safe,
                ..Arpf::new(base, &f.flow.distance)
            }
            .velocity(z),
            Method::Dt => NaturalGradientDt {
                base,
                flow: f.flow.by_ref(),
            }
            .velocity(z),
        }
    }
}
