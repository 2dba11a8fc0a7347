//! What a scenario reports: each pair's metrics and the whole run's summary.

use super::*;

/// The metrics of one (base, modulated) rollout pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairMetrics {
    /// Demonstration the pair starts from (1-based).
    pub demo: usize,
    /// DTWD (58) between base and modulated paths (dataset units).
    pub dtwd: f64,
    /// Classic DTW distance (dataset units).
    pub dtw: f64,
    /// RFC (31).
    pub rfc: f64,
    /// MJ (60).
    pub mj: f64,
    /// VM (32), radians.
    pub vm: f64,
    /// D_min (59) by the ground-truth distance, dataset units.
    pub dmin: f64,
    /// Smallest learned distance along the modulated rollout, dataset units.
    pub dmin_learned: f64,
    /// Smallest ground-truth distance along the base rollout (negative: it crosses the obstacle).
    pub dmin_base: f64,
    /// `dmin > 0`.
    pub collision_free: bool,
    /// The modulated rollout ends within the goal tolerance.
    pub reached_goal: bool,
    /// Distance of the modulated rollout's end from the goal, dataset units.
    pub final_offset: f64,
    /// The same, relative to the extent.
    pub final_offset_rel: f64,
    /// The modulated rollout came to rest at the modulated field's equilibrium (speed below the
    /// stop speed within the goal tolerance of it).
    pub converged: bool,
    /// The modulated rollout ended at rest away from the equilibrium (stuck in front of the
    /// obstacle).
    pub stalled: bool,
    /// Largest executed speed over the skill's largest speed on the base rollout.
    pub max_speed_ratio: f64,
    /// Largest finite condition number (1-norm) of `J_ψ` along the modulated rollout.
    pub max_condition: f64,
    /// Modulated steps.
    pub steps: usize,
    /// Base steps.
    pub steps_base: usize,
    /// Count of modulated steps per flag.
    pub flags: BTreeMap<String, usize>,
    /// Fraction of modulated steps with any flag.
    pub flagged_fraction: f64,
    /// Mean generator evaluations per step.
    pub flow_evaluations: f64,
}

/// What [`AvoidReport::units`] says: the scenario reports in the dataset's own units, where
/// `bench-lasa`'s tables use the scene frame (decision 0009).
pub const REPORT_UNITS: &str =
    "dataset units (LASA: mm) for D_min, DTWD and DTW; the scene frame's are bench-lasa's";

/// A whole scenario's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AvoidReport {
    /// LASA shape.
    pub shape: String,
    /// The units of the pairs' distances (D_min, DTWD, DTW): [`REPORT_UNITS`].
    #[serde(default)]
    pub units: String,
    /// Scenario settings.
    pub config: AvoidConfig,
    /// The scene frame.
    pub frame: SceneFrame,
    /// The shape's extent.
    pub extent: Extent,
    /// The skill's goal, dataset units.
    pub goal: [f64; 2],
    /// Control period (s): the demonstrations' mean sample interval.
    pub dt: f64,
    /// Every pair.
    pub pairs: Vec<PairMetrics>,
    /// All modulated rollouts collision-free by the ground truth.
    pub all_collision_free: bool,
    /// All modulated rollouts reached the goal.
    pub all_reached_goal: bool,
    /// Fraction of base rollouts that cross the obstacle (the scenario's difficulty).
    pub base_collision_fraction: f64,
    /// Largest final offset from the goal, relative to the extent.
    pub max_final_offset_rel: f64,
    /// The modulated field's equilibrium, dataset units: `ψ⁻¹(goal)` for SDC, the goal for SDDC.
    pub equilibrium: [f64; 2],
    /// Its distance from the skill's goal, relative to the extent (fact 3).
    pub equilibrium_offset_rel: f64,
    /// Whether `ψ⁻¹(goal)` was found (SDC, DT); if not, `equilibrium` is the goal and
    /// "converged" is judged against it.
    pub equilibrium_found: bool,
    /// Mean wall time of one modulated control step (µs), this run.
    pub step_us: f64,
}
