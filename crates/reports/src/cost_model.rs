//! The cost-model section of `bench-timing`'s page: each hot path's counted arithmetic against its
//! measured time, the share of one core's peak it reaches, and the bound that arithmetic puts
//! on the flow solvers.

use crate::timing::TimingCell;
use fields::simd::Isa;

/// A row of the cost model: where its time is (table, row, column of a cell) and its counted
/// arithmetic, exact or (`at_least`) a lower bound.
pub struct CostRow {
    /// What the row counts (e.g. "NCDS velocity, 2 × 100").
    pub label: String,
    /// The timing cell that holds its time: (table, row, column).
    pub cell: (&'static str, String, String),
    /// Its counted arithmetic per call.
    pub flops: fields::FlopCount,
    /// Whether the count is a lower bound (work the count cannot see, e.g. library calls).
    pub at_least: bool,
    /// Bytes of weights the path reads per call (its working set beside a few kB of
    /// activations).
    pub weight_bytes: usize,
}

/// The measured rate (GFLOP/s) of a cost row.
fn jet_rate(row: &CostRow, cells: &[TimingCell]) -> Option<f64> {
    let (t, r, c) = &row.cell;
    cells
        .iter()
        .find(|x| x.table == *t && x.row == *r && x.column == *c)
        .map(|x| row.flops.gflops_at(x.ours_us))
}

/// What bounds the cost rows: their working sets against this machine's caches, and the
/// dependency chains the counts cannot see.
fn bounds_paragraph(rows: &[CostRow], caches: &CacheSizes) -> String {
    let largest = rows.iter().map(|r| r.weight_bytes).max().unwrap_or(0);
    let caches = match (&caches.l1_data, &caches.l2) {
        (Some(l1), Some(l2)) => format!("one core's L2 cache ({l2}; L1 data {l1})"),
        _ => "one core's L2 cache (size not readable here)".to_string(),
    };
    format!(
        "\n**What bounds each path.** None of these paths is memory-bound. The largest set of \
         weights a call reads ({:.0} kB) fits in {caches}. Every call reads the same weights \
         again, so after the first state they come from cache. The MLP's layers use fused \
         multiply-adds (`mul_add`); the NCDS layers multiply and add apart (two instructions \
         per multiply-add, so at most half the FMA peak where additions share the FMA ports, \
         somewhat more on cores with separate adders): with `mul_add` the portable level would \
         call the C library's `fma` and every committed result would change in its last bits. \
         Below that ceiling the rates are held down by latency: each `tanh` is a dependent \
         chain of 12 multiply-adds and a division over the 8 lanes of one block (one AVX-512 \
         vector, two AVX2 vectors), and the layer kernels reload each weight once per block \
         of 8 nodes (NCDS) or once per set of streams (MLP). The Bernstein jets are \
         latency-bound too, and not dispatched (baseline SSE2 code): a few hundred operations \
         in short recurrences that depend on each other (de Casteljau), too few to fill the \
         vector units. The Panda's exact search is mostly its bounds: per point 2 × 11 \
         sphere bounds (a square root each), then the cell bounds and fields of the few links \
         whose sphere bound is below the best distance so far (the count is below; decision \
         0010, amended): scalar baseline code over the points one at a time, so a few \
         GFLOP/s. The Hilbert map calls the C library's `exp` \
         once per centre; those calls, not its counted arithmetic, take its time. Nearest point first is latency-bound: the k-d \
         tree query is a chain of dependent loads.\n",
        largest as f64 / 1e3
    )
}

/// One core's cache sizes as the kernel reports them (e.g. "48K", "2048K"); `None` where
/// they cannot be read.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CacheSizes {
    /// The L1 data cache.
    pub l1_data: Option<String>,
    /// The L2 cache.
    pub l2: Option<String>,
}

/// The cost model: every row's counted arithmetic against its measured time, the rate that
/// makes and its share of one core's FMA peak at the kernels' level `level` (`peaks`: the
/// measured peak of every vector level this CPU runs), and what bounds the MLP flow with RK4
/// (`caches`: this machine's, for the working sets).
pub fn cost_model(
    cells: &[TimingCell],
    rows: &[CostRow],
    level: Isa,
    peaks: &[(Isa, f64)],
    caches: &CacheSizes,
) -> String {
    let find = |(t, r, c): &(&str, String, String)| {
        cells
            .iter()
            .find(|x| x.table == *t && x.row == *r && x.column == *c)
            .map(|x| x.ours_us)
    };
    let peak_list = peaks
        .iter()
        .map(|(isa, p)| format!("{} {p:.1} GFLOP/s", isa.name()))
        .collect::<Vec<_>>()
        .join(", ");
    let Some(&(_, peak)) = peaks.iter().find(|(isa, _)| *isa == level) else {
        return format!(
            "\n### Cost model (issue 9)\n\nThe kernels run at the {} level here, which has no \
             fused multiply-add: no peak to compare against.\n",
            level.name()
        );
    };
    let name = level.name();
    let mut out = format!(
        "\n### Cost model (issue 9)\n\n\
         Arithmetic per call counted from each path's loops (`fields::FlopCount`: add, multiply, \
         divide 1, multiply-add 2; calls of library functions are counted apart: the NCDS and \
         MLP make none, their `exp`, `ln(1 + e)` and `tanh` are the polynomials of \
         `fields::fast`; the Hilbert map calls `exp`), against the measured time. The NCDS and MLP kernels run the copies of the highest level this \
         CPU has, here **{name}**, chosen at run time (`fields::simd`, decisions 0016 and 0017). \
         One core's f64 FMA peak per level (12 chains of vector multiply-adds, \
         `experiments::timing::fma_peak_gflops_at`): {peak_list}. Rates are against the {name} peak. \
         Flow rows count the jets alone (≥).\n\n\
         | path | FLOP per call | library calls | weights read | µs | GFLOP/s | of the {name} peak |\n\
         |---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let Some(us) = find(&r.cell) else { continue };
        let ge = if r.at_least { "≥ " } else { "" };
        let rate = r.flops.gflops_at(us);
        out.push_str(&format!(
            "| {} | {ge}{} | {ge}{} | {:.1} kB | {us:.2} | {ge}{rate:.1} | {ge}{:.0} % |\n",
            r.label,
            r.flops.arithmetic,
            r.flops.library_calls,
            r.weight_bytes as f64 / 1e3,
            100.0 * rate / peak
        ));
    }
    out.push_str(&bounds_paragraph(rows, caches));
    // The RK4 target: the lean step's ratio to Convex cannot fall below what the skill and
    // 40 jets at the peak take against the Convex step as measured.
    let skill = find(&("III", "NCDS alone".into(), "—".into()));
    let jet = rows
        .iter()
        .find(|r| r.label.starts_with("MLP SDF: value, gradient, Hessian"));
    let convex = find(&("IV", "SDC step (lean), Convex".into(), "MLP".into()));
    if let (Some(skill), Some(jet), Some(convex)) = (skill, jet, convex) {
        let flops = jet.flops.arithmetic as f64;
        let at_peak = flops / (peak * 1e3);
        let bound = skill + 40.0 * at_peak;
        let target = 5.0 * convex;
        let needed_us = (target - skill) / 40.0;
        let reached = 100.0 * jet_rate(jet, cells).unwrap_or(0.0) / peak;
        let verdict = if bound > target {
            format!(
                "so **no {name} code can meet it**, at any efficiency (the jets reach \
                 {reached:.0} % of the peak today)"
            )
        } else {
            format!(
                "within reach in principle, but only with every jet within {needed_us:.2} µs, \
                 {:.0} GFLOP/s, {:.0} % of the {name} peak sustained over the whole network \
                 (the jets reach {reached:.0} % today)",
                flops / (needed_us * 1e3),
                100.0 * flops / (needed_us * 1e3) / peak
            )
        };
        out.push_str(&format!(
            "\n**MLP with RK4-10 against ≤ 5 × Convex**: RK4 with 10 steps evaluates the \
             network's jet (value, gradient, Hessian: {} FLOP) at least 40 times, Convex once. \
             At the {name} peak a jet takes {at_peak:.2} µs, so the lean RK4-10 step takes at \
             least {skill:.1} µs (the skill alone, measured) + 40 × {at_peak:.2} µs = \
             {bound:.0} µs, against the target 5 × {convex:.1} = {target:.0} µs: {verdict}. For \
             the exact field and the Bernstein fit the jet is cheap against the skill and the \
             target holds.\n",
            jet.flops.arithmetic,
        ));
    }
    out
}
