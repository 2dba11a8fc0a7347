//! Scoring a modulated trajectory against its base trajectory, as a serialisable report.

use formats::fmt;
use formats::trajectory_csv::TrajectoryFile;
use metrics::{CurvatureConfig, MetricError};
use serde::{Deserialize, Serialize};

/// The metrics of one (base, modulated) pair; `None` where an input column is missing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsReport {
    /// DTWD (58) as printed (sum of nearest-point distances, both ways).
    pub dtwd: f64,
    /// Classic dynamic-time-warping distance.
    pub dtw: f64,
    /// RFC (31): `|max κ_base − max κ_m|`.
    pub rfc: f64,
    /// MJ (60): `|max ‖τ̈_base‖ − max ‖τ̈_m‖|`.
    pub mj: f64,
    /// VM (32), radians; needs the `fc*`/`fm*` columns of the modulated file.
    pub vm: Option<f64>,
    /// D_min (59); needs the `gamma` column of the modulated file.
    pub dmin: Option<f64>,
    /// Path length of the modulated trajectory.
    pub path_length: f64,
    /// Path length of the base trajectory.
    pub path_length_base: f64,
    /// Largest curvature of the base trajectory.
    pub max_curvature_base: f64,
    /// Largest curvature of the modulated trajectory.
    pub max_curvature_modulated: f64,
    /// Samples in the base trajectory.
    pub samples_base: usize,
    /// Samples in the modulated trajectory.
    pub samples_modulated: usize,
}

/// Computes every metric the two files allow.
pub fn score(
    base: &TrajectoryFile,
    modulated: &TrajectoryFile,
    curvature: &CurvatureConfig,
) -> Result<MetricsReport, MetricError> {
    let (b, m) = (&base.trajectory, &modulated.trajectory);
    let max_curvature_base = metrics::max_curvature(b, curvature)?;
    let max_curvature_modulated = metrics::max_curvature(m, curvature)?;
    let vm = match (&modulated.base_velocities, &modulated.modulated_velocities) {
        (Some(fc), Some(fm)) => Some(metrics::vm(fc, fm)?),
        _ => None,
    };
    let dmin = modulated.gamma.as_deref().map(metrics::d_min).transpose()?;
    Ok(MetricsReport {
        dtwd: metrics::dtwd(b.states(), m.states())?,
        dtw: metrics::dtw(b.states(), m.states())?,
        rfc: metrics::rfc(b, m, curvature)?,
        mj: metrics::mj(b, m)?,
        vm,
        dmin,
        path_length: metrics::path_length(m.states())?,
        path_length_base: metrics::path_length(b.states())?,
        max_curvature_base,
        max_curvature_modulated,
        samples_base: b.len(),
        samples_modulated: m.len(),
    })
}

impl MetricsReport {
    /// A two-column Markdown table of the report.
    pub fn to_markdown(&self) -> String {
        let opt = |v: Option<f64>| v.map_or("n/a (column missing)".to_string(), fmt);
        let rows = [
            ("DTWD (58)", fmt(self.dtwd)),
            ("DTW", fmt(self.dtw)),
            ("RFC (31)", fmt(self.rfc)),
            ("MJ (60)", fmt(self.mj)),
            ("VM (32) [rad]", opt(self.vm)),
            ("D_min (59)", opt(self.dmin)),
            ("path length (modulated)", fmt(self.path_length)),
            ("path length (base)", fmt(self.path_length_base)),
            ("max curvature (base)", fmt(self.max_curvature_base)),
            (
                "max curvature (modulated)",
                fmt(self.max_curvature_modulated),
            ),
            (
                "samples (base / modulated)",
                format!("{} / {}", self.samples_base, self.samples_modulated),
            ),
        ];
        let mut out = String::from("| metric | value |\n|---|---|\n");
        for (k, v) in rows {
            out.push_str(&format!("| {k} | {v} |\n"));
        }
        out
    }
}
