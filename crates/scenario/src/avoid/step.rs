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

/// One control step of the scenario's method: [`diffeo_flow::execute`] over [`MethodField`],
/// the same step and fallbacks for every method (inside the margin: out along `∇Γ` at the
/// skill's speed; a flow that reaches the barrier: Convex; no usable solve: the skill minus its
/// approach).
pub fn method_step(
    controller: &Controller<2, InScene<'_>, PointRobot<SceneDistance<'_>>, ScenarioBarrier<'_>>,
    config: &AvoidConfig,
    z: &Vector<2>,
) -> Result<Step<2>, FieldError> {
    let method = MethodField {
        field: &controller.field,
        method: config.method,
        t_safe: config.t_save,
    };
    diffeo_flow::execute(&method, &controller.config, z)
}

/// A distance made of separate obstacles, for the modulation of several (which weighs each).
pub trait Obstacles<const N: usize>: ConfigDistanceField<N> {
    /// One obstacle's distance.
    type Part: ConfigDistanceField<N>;
    /// The obstacles one by one when there are several; `None` for one (the distance itself).
    fn parts(&self) -> Option<Vec<Self::Part>>;
}

impl<'a> Obstacles<2> for PointRobot<SceneDistance<'a>> {
    type Part = PointRobot<Placed<'a>>;
    fn parts(&self) -> Option<Vec<Self::Part>> {
        match self.0.parts() {
            [_] => None,
            parts => Some(parts.iter().copied().map(PointRobot).collect()),
        }
    }
}

/// Every method over one skill and one SDF flow, in any dimension: SDC and SDDC are the
/// flow's transform itself, the baselines are built over its skill, distance and flow. As a
/// `fields::VectorField` it is the method's plain velocity (a point where the method is
/// undefined is an error); as a [`diffeo_flow::Avoidance`] it is what the execution step
/// drives.
pub struct MethodField<'b, const N: usize, F, G, B> {
    /// The transform: the skill, the distance and the flow.
    pub field: &'b Transformed<N, F, G, B>,
    /// The method.
    pub method: Method,
    /// ARPF's safety distance (the scenario's `t_save`).
    pub t_safe: f64,
}

/// The methods over a 2-D scenario's field.
pub type ScenarioMethod<'b, 'a> =
    MethodField<'b, 2, InScene<'a>, PointRobot<SceneDistance<'a>>, ScenarioBarrier<'a>>;

/// The per-method dispatch, written once: binds `$m` to the method (a value implementing
/// `VectorField` and `Avoidance`) over the skill `$base` and evaluates `$body`.
macro_rules! with_method {
    ($self:ident, $base:expr, |$m:ident| $body:expr) => {{
        let f = $self.field;
        let distance = &f.flow.distance;
        match $self.method {
            Method::Sdc | Method::Sddc => {
                let $m = f;
                $body
            }
            // One obstacle: the modulation matrix; several: the weighted product of theirs
            // (the union's minimum would hand the modulation a kinked distance).
            Method::Mm => match distance.parts() {
                None => {
                    let $m = ModulatedSkill {
                        base: $base,
                        modulation: ModulationMatrix::new(distance),
                        distance,
                    };
                    $body
                }
                Some(parts) => {
                    let $m = ModulatedSkill {
                        base: $base,
                        modulation: MultiModulation::new(&parts),
                        distance,
                    };
                    $body
                }
            },
            Method::Arpf => {
                let $m = ModulatedSkill {
                    base: $base,
                    modulation: Arpf {
                        t_safe: $self.t_safe,
                        ..Arpf::new(distance)
                    },
                    distance,
                };
                $body
            }
            Method::Dt => {
                let $m = NaturalGradientDt {
                    base: $base,
                    map: f.flow.by_ref(),
                };
                $body
            }
        }
    }};
}

impl<const N: usize, F, G, B> VectorField<N> for MethodField<'_, N, F, G, B>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
    F: VectorField<N> + Copy,
    G: Obstacles<N>,
    B: Barrier<N> + Copy,
{
    fn velocity(&self, z: &Vector<N>) -> Result<Vector<N>, FieldError> {
        with_method!(self, self.field.base, |m| m.velocity(z))
    }
}

impl<const N: usize, F, G, B> Avoidance<N> for MethodField<'_, N, F, G, B>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
    F: VectorField<N> + Copy,
    G: Obstacles<N>,
    B: Barrier<N> + Copy,
{
    fn propose(
        &self,
        z: &Vector<N>,
        convex: bool,
        base_at_state: bool,
    ) -> Result<Proposal<N>, FieldError> {
        if matches!(self.method, Method::Sdc | Method::Sddc) {
            return self.field.propose(z, convex, base_at_state);
        }
        // The skill at the state, evaluated once: the baseline reads it from here too.
        let known = KnownAt::new(self.field.base, *z)?;
        with_method!(self, known, |m| m.propose(z, convex, base_at_state))
    }

    fn fallback_parts(&self, z: &Vector<N>) -> Result<(Vector<N>, f64, Vector<N>), FieldError> {
        // The baselines' fallbacks all read the skill and the distance; building the method
        // (for several obstacles, their parts) would only be thrown away.
        match self.method {
            Method::Sdc | Method::Sddc => self.field.fallback_parts(z),
            _ => skill_and_distance(&self.field.base, &self.field.flow.distance, z),
        }
    }

    fn holds_at_goal(&self) -> bool {
        matches!(self.method, Method::Sdc | Method::Sddc)
    }

    fn approach_share(&self, gamma: f64) -> f64 {
        // The methods bent by the barrier's flow taper with it; the modulations have none.
        match self.method {
            Method::Sdc | Method::Sddc | Method::Dt => self.field.flow.barrier.active_share(gamma),
            _ => 1.0,
        }
    }
}
