//! The distance field of a scenario: the canonical field (exact, fitted or occupancy), placed
//! in the scene frame by scale and translation, with the barrier of the configured kind.

use super::*;

/// The field an obstacle's distance comes from, in the canonical frame (size 1).
#[derive(Debug, Clone, PartialEq)]
pub enum CanonicalSdf {
    /// The exact primitive.
    Exact(Shape2),
    /// A learned fit.
    Fitted(FittedSdf),
    /// A Hilbert map's free-space margin `1 − 2p` (not a distance; the original DT's field).
    Occupancy(baselines::HilbertMap<2>),
}

impl DistanceField<2> for CanonicalSdf {
    fn distance_and_gradient(&self, p: &Vector<2>) -> (f64, Vector<2>) {
        match self {
            Self::Exact(f) => f.distance_and_gradient(p),
            Self::Fitted(f) => f.distance_and_gradient(p),
            Self::Occupancy(f) => f.distance_and_gradient(p),
        }
    }
}

impl DistanceFieldHessian<2> for CanonicalSdf {
    fn distance_gradient_hessian(&self, p: &Vector<2>) -> (f64, Vector<2>, Matrix<2>) {
        match self {
            Self::Exact(f) => f.distance_gradient_hessian(p),
            Self::Fitted(f) => f.distance_gradient_hessian(p),
            Self::Occupancy(f) => f.distance_gradient_hessian(p),
        }
    }
}

/// A canonical field placed in the scene (uniform scale, then translation).
pub type Placed<'a> = Placed2<Scaled<&'a CanonicalSdf>>;

/// Every obstacle of a scene: the union of the placed fields (one part for one obstacle).
pub type SceneDistance<'a> = Union<Placed<'a>>;

/// Places a canonical field at one obstacle, in scene units.
pub fn place_one<'a>(field: &'a CanonicalSdf, at: ObstacleAt, frame: &SceneFrame) -> Placed<'a> {
    let center = frame.to_scene(&Vector::<2>::from(at.center));
    Placed2::new(
        Scaled {
            field,
            scale: at.size / frame.scale / SIZE,
        },
        center,
        0.0,
    )
}

/// Places a canonical field at every obstacle of the scenario, in scene units.
pub fn place<'a>(
    field: &'a CanonicalSdf,
    config: &AvoidConfig,
    frame: &SceneFrame,
) -> SceneDistance<'a> {
    Union::new(
        config
            .obstacles()
            .map(|at| place_one(field, at, frame))
            .collect(),
    )
    .expect("a scenario has at least one obstacle")
}

/// The inverse barrier, optionally cut off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InverseOrCut {
    /// `b_inv` (19).
    Inverse(InverseBarrier),
    /// `b_inv · χ(Γ)` (fact 3).
    Cut(CompactSupport<InverseBarrier>),
}

impl Barrier<2> for InverseOrCut {
    fn eval(
        &self,
        q: &Vector<2>,
        d: &DistanceJet<2>,
    ) -> Result<Option<(f64, Vector<2>)>, FieldError> {
        match self {
            Self::Inverse(b) => b.eval(q, d),
            Self::Cut(b) => b.eval(q, d),
        }
    }

    fn safety_distance(&self) -> f64 {
        match self {
            Self::Inverse(b) => Barrier::<2>::safety_distance(b),
            Self::Cut(b) => Barrier::<2>::safety_distance(b),
        }
    }

    fn active_share(&self, gamma: f64) -> f64 {
        match self {
            Self::Inverse(b) => Barrier::<2>::active_share(b, gamma),
            Self::Cut(b) => Barrier::<2>::active_share(b, gamma),
        }
    }
}

/// The scenario's barrier: with or without the swept factor.
#[derive(Debug, Clone, Copy)]
pub enum ScenarioBarrier<'a> {
    /// Distance-only barrier.
    Plain(InverseOrCut),
    /// Times the swept factor of the skill.
    Swept(Product<InverseOrCut, Swept<InScene<'a>>>),
}

impl Barrier<2> for ScenarioBarrier<'_> {
    fn eval(
        &self,
        q: &Vector<2>,
        d: &DistanceJet<2>,
    ) -> Result<Option<(f64, Vector<2>)>, FieldError> {
        match self {
            Self::Plain(b) => b.eval(q, d),
            Self::Swept(b) => b.eval(q, d),
        }
    }

    fn safety_distance(&self) -> f64 {
        match self {
            Self::Plain(b) => b.safety_distance(),
            Self::Swept(b) => b.safety_distance(),
        }
    }

    fn active_share(&self, gamma: f64) -> f64 {
        match self {
            Self::Plain(b) => b.active_share(gamma),
            Self::Swept(b) => b.active_share(gamma),
        }
    }
}

/// The modulated field of a scenario, in the scene frame.
pub type ScenarioField<'a> =
    Transformed<2, InScene<'a>, PointRobot<SceneDistance<'a>>, ScenarioBarrier<'a>>;

/// Builds the modulated field of a scenario (scene frame).
pub fn scenario_field<'a>(
    skill: InScene<'a>,
    learned: &'a CanonicalSdf,
    config: &AvoidConfig,
    demo_speed: f64,
) -> Result<ScenarioField<'a>> {
    config.validate()?;
    let inverse = InverseBarrier {
        s_grad: config.s_grad,
        t_save: config.t_save,
    };
    let first = match config.support {
        None => InverseOrCut::Inverse(inverse),
        Some([start, end]) => InverseOrCut::Cut(CompactSupport {
            inner: inverse,
            start,
            end,
        }),
    };
    let barrier = if config.swept {
        ScenarioBarrier::Swept(Product(
            first,
            Swept {
                skill,
                speed_floor: config.swept_speed_fraction * demo_speed / skill.frame.scale,
            },
        ))
    } else {
        ScenarioBarrier::Plain(first)
    };
    let distance = PointRobot(place(learned, config, &skill.frame));
    Ok(Transformed {
        base: skill,
        flow: SdfFlow::new(distance, barrier, config.solver.solver(config.flow_steps)),
        // The baselines reuse the field's skill, distance and flow; their variant is unused.
        variant: match config.method {
            Method::Sddc => Change::Sddc,
            _ => Change::Sdc,
        },
        friction: config.friction.map(|beta| Friction { beta }),
    })
}

/// The canonical field of a scenario's SDF kind: the exact primitive for GP, else `fitted`.
pub fn canonical(
    kind: SdfKind,
    obstacle: ObstacleKind,
    fitted: Option<FittedSdf>,
) -> Result<CanonicalSdf> {
    match (kind, fitted) {
        (SdfKind::Gp, _) => Ok(CanonicalSdf::Exact(obstacle.shape())),
        (SdfKind::Hm, _) => Ok(CanonicalSdf::Occupancy(
            crate::obstacles::fit_hilbert_map(obstacle)?.0,
        )),
        (_, Some(f)) => Ok(CanonicalSdf::Fitted(f)),
        (k, None) => bail!(
            "the {} field of the {} needs a fitted model",
            k.name(),
            obstacle.name()
        ),
    }
}

/// A fitted 2-D field of either kind (`sdf_fit` in the I/O layer fits or loads them).
#[derive(Debug, Clone, PartialEq)]
pub enum FittedSdf {
    /// Bernstein polynomial.
    Bp(sdf_bp::BernsteinSdf<2>),
    /// Network.
    Mlp(sdf_mlp::MlpSdf<2>),
}

impl DistanceField<2> for FittedSdf {
    fn distance_and_gradient(&self, p: &Vector<2>) -> (f64, Vector<2>) {
        match self {
            Self::Bp(f) => f.distance_and_gradient(p),
            Self::Mlp(f) => f.distance_and_gradient(p),
        }
    }
}

impl DistanceFieldHessian<2> for FittedSdf {
    fn distance_gradient_hessian(&self, p: &Vector<2>) -> (f64, Vector<2>, Matrix<2>) {
        match self {
            Self::Bp(f) => f.distance_gradient_hessian(p),
            Self::Mlp(f) => f.distance_gradient_hessian(p),
        }
    }
}

/// A scene-frame distance in dataset units: `Γ_x(x) = scale · Γ_z(z(x))`.
pub struct DataDistance<'a> {
    /// The distance in the scene frame.
    pub field: SceneDistance<'a>,
    /// The frame.
    pub frame: SceneFrame,
}

impl DistanceField<2> for DataDistance<'_> {
    fn distance_and_gradient(&self, x: &Vector<2>) -> (f64, Vector<2>) {
        let (v, g) = self.field.distance_and_gradient(&self.frame.to_scene(x));
        (v * self.frame.scale, g)
    }
}

/// The zero level set of `field` placed as in `config`, in dataset units, traced on `grid`
/// (dataset units): the obstacles' outlines, as polylines.
pub fn outlines(
    field: &CanonicalSdf,
    config: &AvoidConfig,
    frame: &SceneFrame,
    grid: &metrics::sdf::Grid2,
) -> Result<Vec<Vec<Vector<2>>>> {
    let data = DataDistance {
        field: place(field, config, frame),
        frame: *frame,
    };
    Ok(metrics::sdf::level_set(&data, grid, 0.0)?)
}

/// The true obstacles' outlines for a scenario's log: the zero level set of the exact
/// primitives, traced on a 201² grid around the obstacles.
pub fn log_outlines(config: &AvoidConfig, frame: &SceneFrame) -> Result<Vec<Outline>> {
    let (mut lower, mut upper) = (
        Vector::<2>::repeat(f64::INFINITY),
        Vector::<2>::repeat(f64::NEG_INFINITY),
    );
    for o in config.obstacles() {
        let c = Vector::<2>::new(o.center[0], o.center[1]);
        lower = lower.inf(&(c - Vector::<2>::repeat(o.size)));
        upper = upper.sup(&(c + Vector::<2>::repeat(o.size)));
    }
    let grid = metrics::sdf::Grid2 {
        lower,
        upper,
        resolution: 201,
    };
    let truth = CanonicalSdf::Exact(config.obstacle.shape());
    Ok(outlines(&truth, config, frame, &grid)?
        .into_iter()
        .enumerate()
        .map(|(k, line)| Outline {
            name: format!("obstacle/{k}"),
            points: line.iter().map(|p| [p.x, p.y]).collect(),
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tapered fallback reads the scenario barrier's share: the cutoff's under the
    /// support, and 1 without one (the swept product multiplies it by the swept factor's 1,
    /// `diffeo-flow`'s tests).
    #[test]
    fn the_scenario_barrier_passes_on_its_supports_share() {
        let inverse = InverseBarrier {
            s_grad: 0.1,
            t_save: 0.1,
        };
        let cut = CompactSupport {
            inner: inverse,
            start: 1.0,
            end: 3.0,
        };
        for gamma in [0.5, 1.0, 1.7, 2.5, 3.0, 4.0] {
            let chi = cut.cutoff(gamma).0;
            let plain = ScenarioBarrier::Plain(InverseOrCut::Cut(cut));
            assert_eq!(plain.active_share(gamma), chi, "{gamma}");
            let uncut = ScenarioBarrier::Plain(InverseOrCut::Inverse(inverse));
            assert_eq!(uncut.active_share(gamma), 1.0, "{gamma}");
        }
        assert_eq!(cut.cutoff(2.0).0, 0.5);
    }
}
