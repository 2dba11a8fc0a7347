//! The robot study's page as `cargo xtask tables` commits it: the tables per task, the chains
//! skill by skill, the perturbations and the loop budget.

use crate::robot_chains::chains_markdown;
use crate::robot_study::{
    LoopReport, PerturbationReport, Row, loop_markdown, perturbation_markdown, tables_markdown,
};

/// The study's page: `title`, the tables of `rows`, its chains skill by skill, the
/// perturbations and, if given, the loop budget.
pub fn page(
    title: &str,
    rows: &[Row],
    perturbations: &[PerturbationReport],
    timing: Option<&LoopReport>,
) -> String {
    let mut out = format!(
        "# {title}\n\nRendered by `cargo xtask tables` from the committed results; do not edit. \
         Rates are successes out of rollouts with Wilson's 95 % interval; the other columns \
         are means with Student's 95 % interval.\n\n"
    );
    out.push_str(&tables_markdown(rows));
    out.push_str(&chains_markdown(rows));
    if !perturbations.is_empty() {
        out.push_str(&perturbation_markdown(perturbations));
    }
    if let Some(t) = timing {
        out.push_str(&loop_markdown(&t.timings, &t.machine));
    }
    out
}
