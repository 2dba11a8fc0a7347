//! The reports of `train-skill`: the reproductions as CSV, another run's summary to compare
//! with, and the per-shape Markdown table.

use std::collections::BTreeMap;

use anyhow::{Context, Result};
use fields::Trajectory;
use metrics::contraction::{self, EigenStats};
use scenario::skill::{Extent, ModelReport, ReproductionScore};
use serde::{Deserialize, Serialize};

/// The reproductions as CSV: `demo,t,x0,x1[,…]`, demonstrations numbered from 1.
pub fn reproductions_csv(rollouts: &[Trajectory]) -> String {
    let dim = rollouts.first().map_or(2, |r| r.dim());
    let mut out = String::from("demo,t");
    for c in 0..dim {
        out.push_str(&format!(",x{c}"));
    }
    out.push('\n');
    for (i, r) in rollouts.iter().enumerate() {
        for (t, x) in r.times().iter().zip(r.states().iter()) {
            out.push_str(&format!("{},{t}", i + 1));
            for v in x {
                out.push_str(&format!(",{v}"));
            }
            out.push('\n');
        }
    }
    out
}

/// Another model's mean per-point DTW (fraction of the extent) per shape, from a
/// `summary.json` of `train-skill` ([`ModelReport`]s) or of `train-ncds`
/// ([`SkillReport`]s): the comparison column of [`reports_markdown`].
pub fn comparison_from_json(text: &str) -> Result<(String, BTreeMap<String, f64>)> {
    if let Ok(reports) = serde_json::from_str::<Vec<ModelReport>>(text) {
        let model = reports
            .first()
            .map_or("other", |r| r.model.as_str())
            .to_string();
        return Ok((
            model,
            reports
                .into_iter()
                .map(|r| (r.shape, r.mean_dtw_fraction))
                .collect(),
        ));
    }
    let reports: Vec<SkillReport> = serde_json::from_str(text)
        .context("neither a train-skill nor a train-ncds summary.json")?;
    Ok((
        "ncds".into(),
        reports
            .into_iter()
            .map(|r| (r.shape, r.mean_dtw_rel))
            .collect(),
    ))
}

/// A Markdown table of reports, one row per shape, with a closing line of totals; with
/// `compare` (a model name and its mean DTW per shape), a column with that model's figure.
pub fn reports_markdown(
    reports: &[ModelReport],
    compare: Option<&(String, BTreeMap<String, f64>)>,
) -> String {
    let other = compare.map_or(String::new(), |(name, _)| {
        format!(" {name} DTW/pt [% ext] |")
    });
    let mut out = format!(
        "| shape | model | repro DTW/pt [% ext] |{other} spread [% ext] | within | max end [% ext] | own-metric grid violating [%] | max excess [1/s] | identity grid ≥ 0 [%] | pair ratio | overshoot bound | train [s] |\n|---|---|---|{}---|---|---|---|---|---|---|---|---|---|\n",
        if compare.is_some() { "---|" } else { "" }
    );
    for r in reports {
        let other = compare.map_or(String::new(), |(_, m)| {
            m.get(&r.shape)
                .map_or(" — |".to_string(), |v| format!(" {:.2} |", 100.0 * v))
        });
        out.push_str(&format!(
            "| {} | {} | {:.2} |{other} {:.2} | {} | {:.3} | {:.1} | {:.1e} | {:.1} | {:.4} | {:.1} | {:.0} |\n",
            r.shape,
            r.model,
            100.0 * r.mean_dtw_fraction,
            100.0 * r.spread_fraction,
            if r.within_spread { "yes" } else { "no" },
            100.0 * r.max_end_fraction,
            100.0 * r.audit.grid_fraction_violating,
            r.audit.grid_max_excess,
            100.0 * r.audit.identity_metric_grid_fraction_violating,
            r.audit.pair_metric_max_ratio,
            r.audit.overshoot_bound,
            r.train_seconds,
        ));
    }
    let within = reports.iter().filter(|r| r.within_spread).count();
    let ends = reports
        .iter()
        .filter(|r| r.max_end_fraction <= 0.005)
        .count();
    let contractive = reports
        .iter()
        .filter(|r| r.audit.grid_fraction_violating == 0.0)
        .count();
    out.push_str(&format!(
        "\n{within} of {n} reproduce within the demonstrations' spread; {ends} of {n} end within 0.5 % of the extent from the goal; {contractive} of {n} contract at the claimed rate on the whole audit grid in their own metric.\n",
        n = reports.len()
    ));
    if let Some((name, m)) = compare {
        let pairs: Vec<(f64, f64)> = reports
            .iter()
            .filter_map(|r| Some((r.mean_dtw_fraction, *m.get(&r.shape)?)))
            .collect();
        let better = pairs.iter().filter(|(a, b)| a < b).count();
        out.push_str(&format!(
            "Lower mean DTW than {name} on {better} of the {} shapes both have.\n",
            pairs.len()
        ));
    }
    let mut dtw: Vec<f64> = reports
        .iter()
        .map(|r| 100.0 * r.mean_dtw_fraction)
        .collect();
    dtw.sort_by(f64::total_cmp);
    if let Some(median) = dtw.get(dtw.len() / 2) {
        out.push_str(&format!(
            "Median mean DTW {median:.2} % of the extent; median training {:.0} s.\n",
            {
                let mut t: Vec<f64> = reports.iter().map(|r| r.train_seconds).collect();
                t.sort_by(f64::total_cmp);
                t[t.len() / 2]
            }
        ));
    }
    out
}

/// A Markdown table of skill reports, with a closing line of totals.
pub fn summary_markdown(reports: &[SkillReport]) -> String {
    use formats::fmt;
    let mut out = String::from(
        "| shape | final loss | repro DTW/pt [% ext] | demo spread [% ext] | within spread | max end [% ext] | grid λmax [1/s] | grid ≥ 0 [%] | rollout ≥ 0 [%] | pair rate min [1/s] | pair growth | train [s] |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in reports {
        out.push_str(&format!(
            "| {} | {} | {:.2} | {:.2} | {} | {:.3} | {} | {:.1} | {:.1} | {} | {:.2} | {:.0} |\n",
            r.shape,
            fmt(r.final_loss),
            100.0 * r.mean_dtw_rel,
            100.0 * r.demo_spread,
            if r.reproduces_within_spread {
                "yes"
            } else {
                "no"
            },
            100.0 * r.max_end_rel,
            fmt(r.audit.grid_max),
            100.0 * r.audit.grid_fraction_non_negative,
            100.0 * r.audit.rollout_fraction_non_negative,
            fmt(r.audit.pair_rate_min),
            r.audit.pair_max_growth,
            r.train_seconds,
        ));
    }
    let within = reports
        .iter()
        .filter(|r| r.reproduces_within_spread)
        .count();
    let ends = reports.iter().filter(|r| r.max_end_rel <= 0.005).count();
    out.push_str(&format!(
        "\n{within} of {} shapes reproduce within the demonstrations' spread; {ends} end within 0.5 % of the extent from the goal.\n",
        reports.len()
    ));
    if reports.is_empty() {
        return out;
    }
    let grid: Vec<f64> = reports
        .iter()
        .map(|r| 100.0 * r.audit.grid_fraction_non_negative)
        .collect();
    let contractive: Vec<&str> = reports
        .iter()
        .filter(|r| r.audit.grid_fraction_non_negative == 0.0)
        .map(|r| r.shape.as_str())
        .collect();
    out.push_str(&format!(
        "The share of grid points with a non-negative symmetric-Jacobian eigenvalue is {} % (median {:.1} %); contractive on the whole grid: {}.\n",
        range_text(&grid, 1),
        crate::timing::median(&grid),
        if contractive.is_empty() {
            "none".to_string()
        } else {
            contractive.join(", ")
        }
    ));
    for fraction in [0.05, 0.01] {
        let epochs: Vec<f64> = reports
            .iter()
            .filter_map(|r| epochs_to_within(&r.loss_every_10_epochs, fraction))
            .map(|e| e as f64)
            .collect();
        if !epochs.is_empty() {
            out.push_str(&format!(
                "The mean loss per 10 epochs stays within {:.0} % of its final value after {} epochs (median {:.0}; {} shapes).\n",
                100.0 * fraction,
                range_text(&epochs, 0),
                crate::timing::median(&epochs),
                epochs.len()
            ));
        }
    }
    out
}

/// "min–max" of `values` with `decimals` decimals.
fn range_text(values: &[f64], decimals: usize) -> String {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    format!("{lo:.decimals$}–{hi:.decimals$}")
}

/// The epochs a run needed: the end of the first 10-epoch window after which every mean loss
/// (this one included) stays within `fraction` of the final one, from
/// [`SkillReport::loss_every_10_epochs`]. `None` for an empty history or a final loss that is
/// not positive and finite.
pub fn epochs_to_within(loss_every_10: &[f64], fraction: f64) -> Option<usize> {
    let last = *loss_every_10.last()?;
    if !(last.is_finite() && last > 0.0) {
        return None;
    }
    let tolerance = fraction * last;
    let outside = loss_every_10
        .iter()
        .rposition(|l| (l - last).abs().is_nan() || (l - last).abs() > tolerance);
    Some(10 * (outside.map_or(0, |i| i + 1) + 1))
}

/// The audit of the learned field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AuditReport {
    /// Grid points per axis over the data box padded by 50 % (25 % of each side on both ends).
    pub grid_per_axis: usize,
    /// Largest eigenvalue of the symmetric Jacobian on the grid: max (1/s).
    pub grid_max: f64,
    /// ... its mean (1/s).
    pub grid_mean: f64,
    /// ... the fraction of grid points where it is ≥ 0.
    pub grid_fraction_non_negative: f64,
    /// The same along the reproductions: max (1/s).
    pub rollout_max: f64,
    /// ... fraction of rollout states where it is ≥ 0.
    pub rollout_fraction_non_negative: f64,
    /// Pairs of rollouts started `pair_offset` × extent apart: smallest average rate (1/s).
    pub pair_rate_min: f64,
    /// ... mean average rate (1/s).
    pub pair_rate_mean: f64,
    /// ... the largest `max_t d(t)/d(0)` (above 1: some pair separated for a while).
    pub pair_max_growth: f64,
    /// The rate the model claims (min ε / time scale, 1/s).
    pub claimed_rate: f64,
}

/// The audit section of a skill report from the grid and rollout eigenvalue statistics and the
/// pair decay of `experiments::skill::run`.
pub fn audit_from(
    stats_grid: EigenStats,
    stats_roll: EigenStats,
    pairs: &[contraction::PairConvergence],
    claimed: f64,
    per_axis: usize,
) -> AuditReport {
    AuditReport {
        grid_per_axis: per_axis,
        grid_max: stats_grid.max,
        grid_mean: stats_grid.mean,
        grid_fraction_non_negative: stats_grid.fraction_non_negative,
        rollout_max: stats_roll.max,
        rollout_fraction_non_negative: stats_roll.fraction_non_negative,
        pair_rate_min: pairs.iter().map(|p| p.rate).fold(f64::INFINITY, f64::min),
        pair_rate_mean: pairs.iter().map(|p| p.rate).sum::<f64>() / pairs.len().max(1) as f64,
        pair_max_growth: pairs.iter().map(|p| p.max_growth).fold(0.0, f64::max),
        claimed_rate: claimed,
    }
}

/// Everything a skill run reports (written as `report.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkillReport {
    /// Shape name.
    pub shape: String,
    /// Whether the model came from the cache.
    pub cache_hit: bool,
    /// Training wall time (s) of the run that produced the model.
    pub train_seconds: f64,
    /// Epochs trained.
    pub epochs: usize,
    /// Final mean loss and its parts `[L_Jac, L_noise, L_ε]`.
    pub final_loss: f64,
    /// See `final_loss`.
    pub final_components: [f64; 3],
    /// Mean loss every 10 epochs.
    pub loss_every_10_epochs: Vec<f64>,
    /// The shape's extent.
    pub extent: Extent,
    /// Per-demo reproduction scores.
    pub reproductions: Vec<ReproductionScore>,
    /// Mean of `dtw_rel` over the demos.
    pub mean_dtw_rel: f64,
    /// Largest `end_rel`.
    pub max_end_rel: f64,
    /// Mean of the demonstrations' own spread (same measure as `dtw_rel`).
    pub demo_spread: f64,
    /// `mean_dtw_rel ≤ demo_spread`.
    pub reproduces_within_spread: bool,
    /// The contraction audit.
    pub audit: AuditReport,
    /// Time of one velocity evaluation (µs), mean over the rollouts' evaluations.
    pub velocity_eval_us: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comparison_reads_either_summary_and_refuses_anything_else() {
        let ncds = r#"[{"shape":"Sine","cache_hit":true,"train_seconds":1.0,"epochs":10,
            "final_loss":0.1,"final_components":[0.1,0.0,0.0],"loss_every_10_epochs":[0.1],
            "extent":{"lo":[0.0,0.0],"hi":[1.0,1.0],"size":1.0},"reproductions":[],
            "mean_dtw_rel":0.126,"max_end_rel":0.0,"demo_spread":0.02,
            "reproduces_within_spread":false,
            "audit":{"grid_per_axis":2,"grid_max":0.0,"grid_mean":0.0,
                     "grid_fraction_non_negative":0.0,"rollout_max":0.0,
                     "rollout_fraction_non_negative":0.0,"pair_rate_min":0.0,
                     "pair_rate_mean":0.0,"pair_max_growth":1.0,"claimed_rate":1.0},
            "velocity_eval_us":1.0}]"#;
        let (model, m) = comparison_from_json(ncds).unwrap();
        assert_eq!(model, "ncds");
        assert_eq!(m.get("Sine"), Some(&0.126));
        let err = comparison_from_json("{\"not\": \"a summary\"}").unwrap_err();
        assert!(format!("{err:#}").contains("summary.json"), "{err:#}");
    }
}
