//! The timing tables of `cargo xtask bench-timing` (decision 0013): the cells measured beside
//! the paper's Tables III, IV and VI, the median that combines rounds, and the Markdown page.

use anyhow::{Context, Result, bail};
use diffeo_flow::FlowSolver;
use scenario::avoid::{Method, SdfKind};
use serde::{Deserialize, Serialize};

mod page;
pub use page::{PageRun, Recorded, page, targets};

/// One measured figure: `{"table", "row", "column", "ours_us", "paper_ms", "ratio"}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimingCell {
    /// The paper's table (or figure) the cell belongs to, e.g. `"III"`.
    pub table: String,
    /// Row label.
    pub row: String,
    /// Column label.
    pub column: String,
    /// Our median time per call (µs).
    pub ours_us: f64,
    /// The paper's figure (ms), where it has one.
    pub paper_ms: Option<f64>,
    /// `paper / ours`: how many times faster ours is (where the paper has a figure).
    pub ratio: Option<f64>,
}

impl TimingCell {
    /// A cell with the ratio filled in from `paper_ms`.
    pub fn new(table: &str, row: &str, column: &str, ours_us: f64, paper_ms: Option<f64>) -> Self {
        Self {
            table: table.into(),
            row: row.into(),
            column: column.into(),
            ours_us,
            paper_ms,
            ratio: paper_ms.map(|p| p * 1e3 / ours_us),
        }
    }
}

/// The median of `v` (the mean of the middle two for an even count); NaN for an empty slice.
pub fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// Cells measured in several rounds (each round every cell once, in the same order) combined
/// cell by cell: the median of the rounds' figures. A burst of interference on the machine then
/// spoils one round of a few cells, not every pass of one cell. Fails if the rounds do not
/// list the same cells.
pub fn combine_rounds(rounds: &[Vec<TimingCell>]) -> Result<Vec<TimingCell>> {
    let first = rounds.first().context("no rounds")?;
    if rounds.iter().any(|r| r.len() != first.len()) {
        bail!("rounds of different lengths");
    }
    let mut out = Vec::with_capacity(first.len());
    for (k, c) in first.iter().enumerate() {
        let mut figures = Vec::with_capacity(rounds.len());
        for r in rounds {
            let other = &r[k];
            if (&other.table, &other.row, &other.column) != (&c.table, &c.row, &c.column) {
                bail!(
                    "round cells differ: {}/{}/{} vs {}/{}/{}",
                    c.table,
                    c.row,
                    c.column,
                    other.table,
                    other.row,
                    other.column
                );
            }
            figures.push(other.ours_us);
        }
        out.push(TimingCell::new(
            &c.table,
            &c.row,
            &c.column,
            median(&figures),
            c.paper_ms,
        ));
    }
    Ok(out)
}

/// The paper's Table III (ms per step, i5-12600K + RTX A2000) for `method` on `field`.
pub fn paper_table_iii(method: Method, field: SdfKind) -> Option<f64> {
    let col = match field {
        SdfKind::Gp => 0,
        SdfKind::Mlp => 1,
        SdfKind::Bp => 2,
        SdfKind::Hm => 3,
    };
    let row: [Option<f64>; 4] = match method {
        Method::Sdc | Method::Sddc | Method::Dt => [Some(2.2), Some(4.0), Some(9.0), Some(2.6)],
        Method::Mm => [Some(1.7), Some(3.0), Some(5.7), None],
        Method::Arpf => [Some(1.2), Some(2.5), Some(5.2), None],
    };
    row[col]
}

/// The paper's NCDS step alone (Table III, ms).
pub const PAPER_NCDS_MS: f64 = 5.1;

/// The paper's Table IV flow time per step (ms) for the solver family on `field`.
pub fn paper_table_iv(solver: FlowSolver, field: SdfKind) -> f64 {
    let col = match field {
        SdfKind::Gp => 0,
        SdfKind::Mlp => 1,
        SdfKind::Bp => 2,
        SdfKind::Hm => 3,
    };
    let row = match solver {
        FlowSolver::Convex => [1.8, 3.4, 7.3, 1.9],
        FlowSolver::Euler { .. } => [3.7, 6.7, 14.8, 3.2],
        FlowSolver::Rk4 { .. } => [10.2, 18.6, 40.5, 10.0],
    };
    row[col]
}

/// A short label of a flow solver: `Convex`, `Euler-10`, `RK4-10`.
pub fn solver_label(solver: FlowSolver) -> String {
    match solver {
        FlowSolver::Convex => "Convex".into(),
        FlowSolver::Euler { steps } => format!("Euler-{steps}"),
        FlowSolver::Rk4 { steps } => format!("RK4-{steps}"),
    }
}

/// A Markdown table per paper table from `cells`: rows × columns in first-seen order, each
/// cell `ours µs (paper ms, ×ratio)`.
pub fn markdown(cells: &[TimingCell]) -> String {
    let mut out = String::new();
    let mut tables: Vec<&str> = Vec::new();
    for c in cells {
        if !tables.contains(&c.table.as_str()) {
            tables.push(&c.table);
        }
    }
    for t in tables {
        let mine: Vec<&TimingCell> = cells.iter().filter(|c| c.table == t).collect();
        let mut rows: Vec<&str> = Vec::new();
        let mut cols: Vec<&str> = Vec::new();
        for c in &mine {
            if !rows.contains(&c.row.as_str()) {
                rows.push(&c.row);
            }
            if !cols.contains(&c.column.as_str()) {
                cols.push(&c.column);
            }
        }
        out.push_str(&format!("\n### {}\n\n| |", table_title(t)));
        for c in &cols {
            out.push_str(&format!(" {c} |"));
        }
        out.push_str("\n|---|");
        out.push_str(&"---|".repeat(cols.len()));
        out.push('\n');
        for r in &rows {
            out.push_str(&format!("| {r} |"));
            for c in &cols {
                match mine.iter().find(|x| x.row == *r && x.column == *c) {
                    Some(x) => out.push_str(&format!(" {} |", cell_text(x))),
                    None => out.push_str(" |"),
                }
            }
            out.push('\n');
        }
    }
    out
}

fn table_title(t: &str) -> String {
    match t {
        "III" => "Table III: time per control step, method × field".into(),
        "IV" => "Table IV: flow (ψ and J_ψ) and SDC step per solver × field".into(),
        "VI" => "Table VI: Panda, one SDC step against a 1000-point cloud".into(),
        "Fig13" => "Fig. 13: Panda SDC step vs. point-cloud size".into(),
        other => format!("Table {other}"),
    }
}

/// `ours µs (paper ms, ×ratio)` with a precision that suits the size.
fn cell_text(c: &TimingCell) -> String {
    let ours = if c.ours_us >= 100.0 {
        format!("{:.0} µs", c.ours_us)
    } else if c.ours_us >= 1.0 {
        format!("{:.1} µs", c.ours_us)
    } else {
        format!("{:.3} µs", c.ours_us)
    };
    match (c.paper_ms, c.ratio) {
        // Below 1 (ours slower), two decimals: ×0 would say nothing.
        (Some(p), Some(r)) if r < 1.0 => format!("{ours} ({p} ms, ×{r:.2})"),
        (Some(p), Some(r)) => format!("{ours} ({p} ms, ×{r:.0})"),
        _ => ours,
    }
}

/// The paper's Table VI (ms): SDC with the RDF against 1000 points, Convex / Euler / RK4.
pub fn paper_table_vi(solver: FlowSolver) -> f64 {
    match solver {
        FlowSolver::Convex => 20.9,
        FlowSolver::Euler { .. } => 41.1,
        FlowSolver::Rk4 { .. } => 91.2,
    }
}

#[cfg(test)]
mod cell_tests {
    use super::{TimingCell, cell_text};

    #[test]
    fn a_cell_reads_ours_the_papers_and_their_ratio_with_decimals_when_ours_is_slower() {
        let faster = TimingCell::new("VI", "row", "Convex", 200.0, Some(20.9));
        assert_eq!(cell_text(&faster), "200 µs (20.9 ms, ×104)");
        let slower = TimingCell::new("VI", "row", "Convex", 13_768.0, Some(2.4));
        assert_eq!(cell_text(&slower), "13768 µs (2.4 ms, ×0.17)");
        assert_eq!(
            cell_text(&TimingCell::new("13", "r", "c", 2.5, None)),
            "2.5 µs"
        );
    }
}
