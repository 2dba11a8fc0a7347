//! A rollout's settings: how the skill is bent, over which robot field, with which flow
//! solver, cloud and tracker.

use diffeo_flow::FlowSolver;
use serde::{Deserialize, Serialize};
use workcell::Tracker;

/// How the skill is bent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// The skill alone.
    Skill,
    /// SDC (27) over the robot field.
    Sdc,
    /// SDDC (26) over the robot field.
    Sddc,
    /// Baseline: the modulation matrix (34) in joint space.
    Mm,
    /// Baseline: the repulsive potential field (37)-(38), `t_safe` the barrier's `t_save`.
    Arpf,
    /// Baseline: the diffeomorphic transform with the natural-gradient pullback (36) over the
    /// same flow.
    Dt,
}

impl Method {
    /// The name in tables and identifiers.
    pub fn name(self) -> &'static str {
        match self {
            Method::Skill => "skill",
            Method::Sdc => "sdc",
            Method::Sddc => "sddc",
            Method::Mm => "mm",
            Method::Arpf => "arpf",
            Method::Dt => "dt",
        }
    }
}

/// The flow's solver, by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Solver {
    /// One step.
    Convex,
    /// 10 Euler steps.
    Euler,
    /// 10 RK4 steps.
    Rk4,
}

impl Solver {
    /// The flow solver.
    pub fn flow(self) -> FlowSolver {
        match self {
            Solver::Convex => FlowSolver::Convex,
            Solver::Euler => FlowSolver::Euler { steps: 10 },
            Solver::Rk4 => FlowSolver::Rk4 { steps: 10 },
        }
    }

    /// The name in tables and identifiers.
    pub fn name(self) -> &'static str {
        match self {
            Solver::Convex => "convex",
            Solver::Euler => "euler",
            Solver::Rk4 => "rk4",
        }
    }
}

/// Which tracker follows the references.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrackerKind {
    /// [`Tracker::Ideal`].
    Ideal,
    /// [`Tracker::Impedance`] at the default frequency.
    Impedance,
}

impl TrackerKind {
    /// The tracker.
    pub fn tracker(self) -> Tracker {
        match self {
            TrackerKind::Ideal => Tracker::Ideal,
            TrackerKind::Impedance => Tracker::default(),
        }
    }
}

/// The robot field the avoidance bends the skill with.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum RobotField {
    /// The learned robot distance field (m), the held object's exact field attached.
    #[default]
    Rdf,
    /// The configuration-space distance field's stored sets (rad), the held object's sets
    /// added (`cdf::CdfData::holding`), with its barrier [`crate::timing::CDF_BARRIER`].
    Cdf,
    /// The configuration-space distance field's distilled network (rad; `cdf::CdfNet`), for
    /// the robot holding the object distilled from the stored sets holding it.
    #[serde(rename = "cdf-net")]
    CdfNet,
    /// The distilled network of the bare robot for its links and, for the held object, its
    /// exact distance over the bound of its lever arms (rad; `cdf::HeldByLever`).
    #[serde(rename = "cdf-net+lever")]
    CdfNetLever,
}

impl RobotField {
    /// The name in tables and identifiers.
    pub fn name(self) -> &'static str {
        match self {
            RobotField::Rdf => "rdf",
            RobotField::Cdf => "cdf",
            RobotField::CdfNet => "cdf-net",
            RobotField::CdfNetLever => "cdf-net+lever",
        }
    }
}

/// One rollout's settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RolloutSpec {
    /// How the skill is bent.
    pub method: Method,
    /// The flow's solver (SDC/SDDC).
    pub solver: Solver,
    /// The distance to the cloud from the point nearest the robot's surface samples only,
    /// instead of the minimum over every point.
    pub nearest_first: bool,
    /// The held object's field is part of the robot field the avoidance uses (the camera's
    /// filter always knows the grasp).
    pub attached: bool,
    /// The tracker.
    pub tracker: TrackerKind,
    /// The avoidance sees the exact surface-sampled cloud of the whole kitchen from the start
    /// (`EXACT_SPACING`, merged into the 2 cm map) instead of the camera's.
    #[serde(default)]
    pub exact_cloud: bool,
    /// The robot field of SDC/SDDC (results before it was a choice are the robot field's).
    #[serde(default)]
    pub field: RobotField,
    /// The barrier with a compact support: cut smoothly to zero between
    /// [`SUPPORT`](super::SUPPORT)'s two distances (docs/method.md §3, fact 3), so the flow
    /// leaves a goal near the scene where it is (results before it was a choice have none).
    #[serde(default)]
    pub support: bool,
    /// The ill-conditioned fallback keeps the approach to the obstacle where the support has
    /// cut the barrier ([`diffeo_flow::ApproachFallback::Tapered`]) instead of removing all of
    /// it (results before it was a choice remove it).
    #[serde(default)]
    pub tapered_fallback: bool,
}

impl RolloutSpec {
    /// The execution step's fallback of this spec.
    pub fn fallback(&self) -> diffeo_flow::ApproachFallback {
        if self.tapered_fallback {
            diffeo_flow::ApproachFallback::Tapered
        } else {
            diffeo_flow::ApproachFallback::Removed
        }
    }
}

/// The exact cloud's sample spacing (m): about one sample per 1.5 × 1.5 cm of surface before
/// the 2 cm voxels merge them.
pub const EXACT_SPACING: f64 = 0.015;
