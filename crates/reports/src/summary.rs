//! A summary of LASA shapes: size, timing and spread of the demonstrations, how well the
//! recorded velocities agree with finite differences of the positions, and the metrics of two
//! demonstrations of the same shape against each other (the natural scale of every metric:
//! a modulation that changes a skill less than a second demonstration does is a small change).

use formats::fmt;
use formats::lasa::Shape;
use metrics::{CurvatureConfig, MetricError};
use serde::{Deserialize, Serialize};

/// The summary of one shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShapeSummary {
    /// Shape name.
    pub name: String,
    /// Number of demonstrations.
    pub demos: usize,
    /// Samples per demonstration (the smallest, if they differ).
    pub samples: usize,
    /// Mean duration of a demonstration (s).
    pub duration_s: f64,
    /// Mean path length of a demonstration (mm).
    pub path_length_mm: f64,
    /// Mean distance of the start points from their centroid (mm).
    pub start_spread_mm: f64,
    /// Largest distance of a final point from the origin (mm): LASA's goal is the origin.
    pub goal_offset_mm: f64,
    /// Mean over samples and demos of `‖v_recorded − v_fd‖`, relative to the mean speed.
    pub velocity_fd_rel_error: f64,
    /// DTWD (58) of demo 2 against demo 1 (mm).
    pub dtwd_demo2_vs_1: f64,
    /// DTW of demo 2 against demo 1 (mm).
    pub dtw_demo2_vs_1: f64,
    /// RFC (31) of demo 2 against demo 1 (1/mm).
    pub rfc_demo2_vs_1: f64,
    /// MJ (60) of demo 2 against demo 1 (mm/s²).
    pub mj_demo2_vs_1: f64,
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Summarises one shape.
pub fn summarize(shape: &Shape, curvature: &CurvatureConfig) -> Result<ShapeSummary, MetricError> {
    let n = shape.demos.len();
    if n < 2 {
        return Err(MetricError::TooShort {
            what: "a shape summary (two demos compared)",
            needed: 2,
            found: n,
        });
    }
    let mean = |f: &dyn Fn(&formats::lasa::Demonstration) -> Result<f64, MetricError>| -> Result<f64, MetricError> {
        let mut s = 0.0;
        for d in &shape.demos {
            s += f(d)?;
        }
        Ok(s / n as f64)
    };
    let duration_s = mean(&|d| Ok(d.trajectory.duration()))?;
    let path_length_mm = mean(&|d| metrics::path_length(d.trajectory.states()))?;
    let starts: Vec<&[f64]> = shape
        .demos
        .iter()
        .map(|d| d.trajectory.states().get(0))
        .collect();
    let centroid = [0, 1].map(|c| starts.iter().map(|s| s[c]).sum::<f64>() / n as f64);
    let start_spread_mm = starts
        .iter()
        .map(|s| norm(&[s[0] - centroid[0], s[1] - centroid[1]]))
        .sum::<f64>()
        / n as f64;
    let goal_offset_mm = shape
        .demos
        .iter()
        .map(|d| norm(d.trajectory.states().get(d.trajectory.len() - 1)))
        .fold(0.0, f64::max);
    let velocity_fd_rel_error = mean(&|d| {
        let (fd, _) = metrics::derivatives(&d.trajectory)?;
        let recorded = d
            .trajectory
            .velocities()
            .ok_or(MetricError::NoDefinedSamples {
                what: "velocity check",
                reason: "the demonstration has no recorded velocities",
            })?;
        let mean_speed = metrics::path_length(d.trajectory.states())? / d.trajectory.duration();
        let err: f64 = fd
            .iter()
            .zip(recorded.iter())
            .map(|(a, b)| norm(&[a[0] - b[0], a[1] - b[1]]))
            .sum::<f64>()
            / fd.len() as f64;
        Ok(err / mean_speed)
    })?;
    let (a, b) = (&shape.demos[0].trajectory, &shape.demos[1].trajectory);
    Ok(ShapeSummary {
        name: shape.name.to_string(),
        demos: n,
        samples: shape
            .demos
            .iter()
            .map(|d| d.trajectory.len())
            .min()
            .unwrap_or(0),
        duration_s,
        path_length_mm,
        start_spread_mm,
        goal_offset_mm,
        velocity_fd_rel_error,
        dtwd_demo2_vs_1: metrics::dtwd(a.states(), b.states())?,
        dtw_demo2_vs_1: metrics::dtw(a.states(), b.states())?,
        rfc_demo2_vs_1: metrics::rfc(a, b, curvature)?,
        mj_demo2_vs_1: metrics::mj(a, b)?,
    })
}

/// The summaries as a Markdown table.
pub fn to_markdown(rows: &[ShapeSummary]) -> String {
    let mut out = String::from(
        "| shape | demos × samples | duration [s] | path [mm] | start spread [mm] | goal offset [mm] | vel. vs FD | DTWD 2↔1 [mm] | DTW 2↔1 [mm] | RFC 2↔1 [1/mm] | MJ 2↔1 [mm/s²] |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        out.push_str(&format!(
            "| {} | {} × {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.name,
            r.demos,
            r.samples,
            fmt(r.duration_s),
            fmt(r.path_length_mm),
            fmt(r.start_spread_mm),
            fmt(r.goal_offset_mm),
            fmt(r.velocity_fd_rel_error),
            fmt(r.dtwd_demo2_vs_1),
            fmt(r.dtw_demo2_vs_1),
            fmt(r.rfc_demo2_vs_1),
            fmt(r.mj_demo2_vs_1),
        ));
    }
    out
}
