//! A scenario's settings: the method, the field kind, the flow solver, the obstacles and the
//! barrier, with their validation.

use super::*;

/// The largest `s_grad` and `t_save` a scenario accepts (scene units, a tenth of the scene).
pub const MAX_BARRIER_PARAMETER: f64 = 1.0;

/// The most steps a multi-step flow solver may take per control step.
pub const MAX_FLOW_STEPS: usize = 1000;

/// Size of every shape's bounding box (larger side) in scene units.
pub const SCENE_EXTENT: f64 = 10.0;

/// The modulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Coordinate change (27).
    Sdc,
    /// Differential coordinate change (26).
    Sddc,
    /// Baseline: modulation matrix (34), `ρ = p = 1`.
    Mm,
    /// Baseline: repulsive potential field (37)-(38), `η = 1e-4`, `t_safe = t_save`.
    Arpf,
    /// Baseline: diffeomorphic transform with the natural-gradient pullback (36), same ψ.
    Dt,
}

impl Method {
    /// The name in tables and figures.
    pub fn label(self) -> &'static str {
        match self {
            Self::Sdc => "SDC",
            Self::Sddc => "SDDC",
            Self::Mm => "MM",
            Self::Arpf => "ARPF",
            Self::Dt => "DT",
        }
    }
}

/// Where the method's distance comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum SdfKind {
    /// The exact primitive ("geometric primitive" in the paper).
    Gp,
    /// Bernstein polynomial fit (cached).
    Bp,
    /// Neural network fit (cached).
    Mlp,
    /// Hilbert map: occupancy by logistic regression on RBF features, the original DT's model,
    /// used as the margin 1 − 2p (fitted on the fly).
    Hm,
}

impl SdfKind {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Gp => "gp",
            Self::Bp => "bp",
            Self::Mlp => "mlp",
            Self::Hm => "hm",
        }
    }
}

/// The flow solver family (steps from [`AvoidConfig::flow_steps`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum SolverKind {
    /// One explicit step over the horizon.
    Convex,
    /// Explicit Euler, `flow_steps` steps (`--flow-steps`).
    Euler,
    /// Classical Runge–Kutta, `flow_steps` steps (`--flow-steps`).
    Rk4,
}

impl SolverKind {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Convex => "convex",
            Self::Euler => "euler",
            Self::Rk4 => "rk4",
        }
    }

    /// The solver with `steps` steps (ignored by Convex).
    pub fn solver(self, steps: usize) -> FlowSolver {
        match self {
            Self::Convex => FlowSolver::Convex,
            Self::Euler => FlowSolver::Euler { steps },
            Self::Rk4 => FlowSolver::Rk4 { steps },
        }
    }
}

/// Everything that defines a scenario besides the skill and the learned field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AvoidConfig {
    /// Obstacle kind.
    pub obstacle: ObstacleKind,
    /// Obstacle centre (the canonical shape's origin), dataset units.
    pub center: [f64; 2],
    /// Obstacle size (longer side of its bounding box; a circle's diameter), dataset units.
    pub size: f64,
    /// Modulation.
    pub method: Method,
    /// Multiply the barrier by the swept factor (20)/(21).
    pub swept: bool,
    /// Friction β (28)-(29), scene units; `None` for no friction.
    pub friction: Option<f64>,
    /// Distance field kind.
    pub sdf: SdfKind,
    /// Flow solver.
    pub solver: SolverKind,
    /// Steps of the Euler and RK4 solvers.
    pub flow_steps: usize,
    /// Barrier gain (scene units).
    pub s_grad: f64,
    /// Safety distance (scene units).
    pub t_save: f64,
    /// Compact support `[start, end]` of the barrier (scene units), or none.
    pub support: Option<[f64; 2]>,
    /// Swept factor's speed floor, as a fraction of the demonstrations' mean speed.
    pub swept_speed_fraction: f64,
    /// Rollouts run for at most this multiple of the longest demonstration's duration.
    pub horizon_factor: f64,
    /// A rollout has converged once its speed is below this fraction of the demos' mean speed.
    pub stop_speed_fraction: f64,
    /// A rollout reached the goal if it ends within this fraction of the extent from it.
    pub goal_tolerance: f64,
    /// Roll out from this demonstration's start only (1-based); `None`: from every start.
    pub only_demo: Option<usize>,
    /// Executed speeds are capped at this multiple of the demonstrations' mean speed, for
    /// every method alike (the actuators' limit; steps flagged `saturated`). `None`: no cap.
    pub speed_limit_factor: Option<f64>,
    /// Seed (recorded; the scenario itself has no random choice).
    pub seed: u64,
    /// More obstacles of the same kind (the scene is their union with the first, e.g. the
    /// paper's two circles of Fig. 14); empty for one obstacle.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub extra: Vec<ObstacleAt>,
}

/// Where another obstacle of a scenario's kind is, and how large.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObstacleAt {
    /// Centre, dataset units.
    pub center: [f64; 2],
    /// Size (as [`AvoidConfig::size`]), dataset units.
    pub size: f64,
}

impl AvoidConfig {
    /// The paper's defaults for `method` (`s_grad` 0.1 for SDC, 0.05 for SDDC; `t_save` 0.1),
    /// Convex solver, exact field, no swept factor, no friction, no compact support.
    pub fn new(obstacle: ObstacleKind, center: [f64; 2], size: f64, method: Method) -> Self {
        Self {
            obstacle,
            center,
            size,
            method,
            swept: false,
            friction: None,
            sdf: SdfKind::Gp,
            solver: SolverKind::Convex,
            flow_steps: 10,
            s_grad: match method {
                Method::Sddc => 0.05,
                _ => 0.1,
            },
            t_save: 0.1,
            support: None,
            swept_speed_fraction: 0.05,
            horizon_factor: 2.0,
            stop_speed_fraction: 1e-2,
            goal_tolerance: 0.01,
            only_demo: None,
            speed_limit_factor: Some(20.0),
            seed: 0,
            extra: Vec::new(),
        }
    }

    /// Every obstacle of the scene: the first, then [`Self::extra`].
    pub fn obstacles(&self) -> impl Iterator<Item = ObstacleAt> + '_ {
        std::iter::once(ObstacleAt {
            center: self.center,
            size: self.size,
        })
        .chain(self.extra.iter().copied())
    }

    /// Checks the settings: finite centres, positive sizes, at most
    /// [`baselines::MAX_OBSTACLES`] obstacles, `s_grad > 0`, `t_save ≥ 0`,
    /// `t_save ≤ start < end` for the compact support, positive friction β, at least one flow
    /// step, positive tolerances.
    pub fn validate(&self) -> Result<()> {
        for o in self.obstacles() {
            if !o.center.iter().all(|c| c.is_finite()) {
                bail!("obstacle centre {:?} is not finite", o.center);
            }
            if !(o.size > 0.0 && o.size.is_finite()) {
                bail!("obstacle size {} must be positive", o.size);
            }
        }
        if self.extra.len() + 1 > baselines::MAX_OBSTACLES {
            bail!(
                "{} obstacles given, at most {} supported",
                self.extra.len() + 1,
                baselines::MAX_OBSTACLES
            );
        }
        if !(self.s_grad > 0.0 && self.s_grad.is_finite() && self.t_save >= 0.0) {
            bail!(
                "need s_grad > 0 and t_save ≥ 0 (got {}, {})",
                self.s_grad,
                self.t_save
            );
        }
        if self.s_grad > MAX_BARRIER_PARAMETER || self.t_save > MAX_BARRIER_PARAMETER {
            bail!(
                "s_grad {} and t_save {} must be at most {MAX_BARRIER_PARAMETER} scene units (a tenth of the scene; the paper's values are 0.05–0.2 and 0.1): larger ones move the whole scene, the goal with it",
                self.s_grad,
                self.t_save
            );
        }
        if let Some([start, end]) = self.support
            && !(start >= self.t_save && end > start && end.is_finite())
        {
            bail!(
                "compact support needs t_save ≤ start < end (got [{start}, {end}], t_save {})",
                self.t_save
            );
        }
        if let Some(beta) = self.friction
            && !(beta > 0.0 && beta.is_finite())
        {
            bail!("friction β must be positive (got {beta})");
        }
        if self.flow_steps == 0 || self.flow_steps > MAX_FLOW_STEPS {
            bail!(
                "the flow needs 1 to {MAX_FLOW_STEPS} steps (got {}; 10 is the benchmark's)",
                self.flow_steps
            );
        }
        if self.only_demo == Some(0) {
            bail!("demonstrations are numbered from 1");
        }
        if let Some(f) = self.speed_limit_factor
            && !(f > 0.0 && f.is_finite())
        {
            bail!("the speed limit factor must be positive (got {f})");
        }
        if !(self.horizon_factor > 0.0
            && self.stop_speed_fraction > 0.0
            && self.goal_tolerance > 0.0
            && self.swept_speed_fraction > 0.0)
        {
            bail!("horizon, stop speed, goal tolerance and swept speed floor must be positive");
        }
        Ok(())
    }

    /// The `scenario` record of the MCAP log (docs/mcap.md).
    pub fn scenario_metadata(&self, shape: &str) -> BTreeMap<String, String> {
        let json = |v: serde_json::Value| v.to_string();
        let mut m = BTreeMap::new();
        m.insert("shape".into(), shape.to_string());
        m.insert(
            "method".into(),
            json(serde_json::json!(self.method)).replace('"', ""),
        );
        m.insert("swept".into(), self.swept.to_string());
        m.insert("friction".into(), json(serde_json::json!(self.friction)));
        m.insert("sdf".into(), self.sdf.name().into());
        m.insert("solver".into(), self.solver.name().into());
        m.insert("flow_steps".into(), self.flow_steps.to_string());
        m.insert("obstacle".into(), self.obstacle.name().into());
        m.insert(
            "obstacle_center".into(),
            json(serde_json::json!(self.center)),
        );
        m.insert("obstacle_size".into(), json(serde_json::json!(self.size)));
        if !self.extra.is_empty() {
            m.insert(
                "extra_obstacles".into(),
                json(serde_json::json!(self.extra)),
            );
        }
        m.insert(
            "barrier".into(),
            json(serde_json::json!({
                "s_grad": self.s_grad,
                "t_save": self.t_save,
                "support": self.support,
                "units": "scene",
                "scene_extent": SCENE_EXTENT,
            })),
        );
        if let Some(d) = self.only_demo {
            m.insert("only_demo".into(), d.to_string());
        }
        m.insert(
            "speed_limit_factor".into(),
            json(serde_json::json!(self.speed_limit_factor)),
        );
        m.insert("seed".into(), self.seed.to_string());
        m
    }
}
