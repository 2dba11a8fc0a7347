//! The reports of `train-skill`: the reproductions as CSV, another run's summary to compare
//! with, and the per-shape Markdown table.

use super::*;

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
/// ([`crate::skill::SkillReport`]s): the comparison column of [`reports_markdown`].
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
    let reports: Vec<crate::skill::SkillReport> = serde_json::from_str(text)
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
