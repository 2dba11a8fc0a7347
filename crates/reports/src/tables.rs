//! The benchmark's sums and tables: aggregates of results, the committed groups of a
//! many-shape run, the paper's values, and the Markdown tables.

use std::collections::BTreeMap;

use anyhow::Result;
use scenario::avoid::{Method, SCENE_EXTENT, SdfKind, SolverKind};
use scenario::bench::{JobResult, SUPPORT_ROWS, TABLE_II, TableRow};
use scenario::obstacles::ObstacleKind;
use serde::{Deserialize, Serialize};

/// Means of the paper's metrics over a group of results, in scene units (the shape spans
/// [`SCENE_EXTENT`]): lengths divided by the frame's scale, curvatures multiplied by it,
/// accelerations divided by it; time in seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aggregate {
    /// Results in the group.
    pub count: usize,
    /// Of which failed to run (excluded from the means, counted as failures).
    pub errors: usize,
    /// Mean MJ (60), scene units per s².
    pub mj: f64,
    /// Mean RFC (31), 1 / scene unit.
    pub rfc: f64,
    /// Mean VM (32), radians.
    pub vm: f64,
    /// Mean DTWD (58), scene units.
    pub dtwd: f64,
    /// Mean D_min (59) by the ground truth, scene units.
    pub dmin: f64,
    /// Fraction collision-free and at the goal.
    pub success: f64,
    /// Fraction collision-free by the ground truth (whether or not at the goal): the safety
    /// part of success, apart from whether the skill reaches its goal at all.
    pub collision_free: f64,
    /// Fraction that did not reach their own equilibrium: at rest in front of the obstacle
    /// or still moving at the end of the horizon (stuck).
    pub stuck: f64,
    /// Fraction at rest at their own equilibrium, which is away from the goal (SDC's and DT's
    /// `ψ⁻¹(goal)` next to an obstacle near the goal).
    pub off_goal: f64,
    /// Fraction with at least one step at the speed limit.
    pub saturated: f64,
}

/// Running sums of one group of results: what [`Aggregate`] is computed from, and what a
/// committed many-shape result set keeps instead of every rollout (sums of different groups
/// merge exactly into the sums of their union, up to the order of floating-point additions).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Sums {
    /// Results.
    pub count: usize,
    /// Of which failed to run.
    pub errors: usize,
    /// Sum of MJ over the results that ran, scene units per s².
    pub mj: f64,
    /// Sum of RFC, 1 / scene unit.
    pub rfc: f64,
    /// Sum of VM, radians.
    pub vm: f64,
    /// Sum of DTWD, scene units.
    pub dtwd: f64,
    /// Sum of D_min, scene units.
    pub dmin: f64,
    /// Results collision-free and at the goal.
    pub success: usize,
    /// Results collision-free by the ground truth, at the goal or not.
    #[serde(default)]
    pub collision_free: usize,
    /// Results stuck (see [`Aggregate::stuck`]).
    pub stuck: usize,
    /// Results at rest off the goal (see [`Aggregate::off_goal`]).
    pub off_goal: usize,
    /// Results with a step at the speed limit.
    pub saturated: usize,
}

impl Sums {
    /// Adds one result (lengths to scene units by its frame's scale).
    pub fn add(&mut self, r: &JobResult) {
        self.count += 1;
        let Some(m) = &r.metrics else {
            self.errors += 1;
            return;
        };
        self.mj += m.mj / r.scale;
        self.rfc += m.rfc * r.scale;
        self.vm += m.vm;
        self.dtwd += m.dtwd / r.scale;
        self.dmin += m.dmin / r.scale;
        self.success += usize::from(r.success());
        self.collision_free += usize::from(m.collision_free);
        self.stuck += usize::from(m.stalled || (!m.converged && !m.reached_goal));
        self.off_goal += usize::from(m.converged && !m.reached_goal);
        self.saturated += usize::from(m.flags.get("saturated").is_some_and(|&n| n > 0));
    }

    /// Adds another group's sums.
    pub fn merge(&mut self, o: &Sums) {
        self.count += o.count;
        self.errors += o.errors;
        self.mj += o.mj;
        self.rfc += o.rfc;
        self.vm += o.vm;
        self.dtwd += o.dtwd;
        self.dmin += o.dmin;
        self.success += o.success;
        self.collision_free += o.collision_free;
        self.stuck += o.stuck;
        self.off_goal += o.off_goal;
        self.saturated += o.saturated;
    }

    /// The means (`None` for an empty group): metrics over the results that ran, rates over
    /// every result (one that failed to run counts as a failure).
    pub fn aggregate(&self) -> Option<Aggregate> {
        if self.count == 0 {
            return None;
        }
        let ran = (self.count - self.errors).max(1) as f64;
        let all = self.count as f64;
        Some(Aggregate {
            count: self.count,
            errors: self.errors,
            mj: self.mj / ran,
            rfc: self.rfc / ran,
            vm: self.vm / ran,
            dtwd: self.dtwd / ran,
            dmin: self.dmin / ran,
            success: self.success as f64 / all,
            collision_free: self.collision_free as f64 / all,
            stuck: self.stuck as f64 / all,
            off_goal: self.off_goal as f64 / all,
            saturated: self.saturated as f64 / all,
        })
    }
}

/// The means of `results` (`None` for an empty group).
pub fn aggregate<'a>(results: impl IntoIterator<Item = &'a JobResult>) -> Option<Aggregate> {
    let mut sums = Sums::default();
    for r in results {
        sums.add(r);
    }
    sums.aggregate()
}

/// The results of one shape, obstacle, method variant, field, solver and barrier gain, over
/// the obstacle's placements: the unit of the committed many-shape results
/// (`docs/benchmarks/lasa-all-groups.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Group {
    /// LASA shape.
    pub shape: String,
    /// Obstacle kind.
    pub obstacle: ObstacleKind,
    /// Method and swept factor.
    pub variant: TableRow,
    /// Distance field.
    pub sdf: SdfKind,
    /// Flow solver.
    pub solver: SolverKind,
    /// Barrier gain; `None`: the method's default.
    pub s_grad: Option<f64>,
    /// Obstacles in the scene (2: the two-circle scene).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub obstacles: usize,
    /// The sums over the group's results.
    pub sums: Sums,
}

fn one() -> usize {
    1
}

fn is_one(n: &usize) -> bool {
    *n == 1
}

/// The results grouped by everything but the placement, in a fixed order (shape, obstacle,
/// method, swept, field, solver, gain).
pub fn group_results(results: &[JobResult]) -> Vec<Group> {
    type Key = (
        String,
        usize,
        ObstacleKind,
        TableRow,
        SdfKind,
        SolverKind,
        Option<u64>,
    );
    let mut groups: BTreeMap<Key, Group> = BTreeMap::new();
    for r in results {
        let j = &r.job;
        let obstacles = 1 + usize::from(j.placement.second.is_some());
        let key = (
            j.shape.clone(),
            obstacles,
            j.placement.obstacle,
            j.variant,
            j.sdf,
            j.solver,
            j.s_grad.map(f64::to_bits),
        );
        groups
            .entry(key)
            .or_insert_with(|| Group {
                shape: j.shape.clone(),
                obstacle: j.placement.obstacle,
                variant: j.variant,
                sdf: j.sdf,
                solver: j.solver,
                s_grad: j.s_grad,
                obstacles,
                sums: Sums::default(),
            })
            .sums
            .add(r);
    }
    groups.into_values().collect()
}

/// The means over a set of groups (`None` if they hold no result).
pub fn aggregate_groups<'a>(groups: impl IntoIterator<Item = &'a Group>) -> Option<Aggregate> {
    let mut sums = Sums::default();
    for g in groups {
        sums.merge(&g.sums);
    }
    sums.aggregate()
}

/// The paper's Table II cells (GP, MLP, BP): MJ, RFC, VM, DTWD, D_min per row of [`TABLE_II`].
pub const PAPER_TABLE_II: [[[f64; 5]; 3]; 8] = [
    [
        [0.62e-4, 8.80, 0.57, 184.2, 0.31],
        [4.02e-4, 7.78, 0.61, 174.2, 0.34],
        [1.51e-4, 4.38, 0.74, 222.4, 0.31],
    ],
    [
        [0.62e-4, 3.75, 0.54, 127.8, 0.32],
        [3.37e-4, 6.96, 0.47, 129.9, 0.33],
        [1.16e-4, 4.14, 0.49, 134.8, 0.30],
    ],
    [
        [5.08e-4, 23.58, 0.20, 104.1, 0.35],
        [7.44e-4, 28.47, 0.20, 98.5, 0.37],
        [3.16e-4, 8.42, 0.10, 98.8, 0.34],
    ],
    [
        [3.93e-4, 21.26, 0.15, 99.9, 0.34],
        [6.33e-4, 27.79, 0.15, 97.7, 0.35],
        [2.12e-4, 7.71, 0.09, 95.4, 0.33],
    ],
    [
        [0.42e-4, 9.74, 0.42, 151.3, 0.40],
        [3.27e-4, 12.31, 0.34, 132.9, 0.41],
        [1.58e-4, 5.32, 0.42, 156.8, 0.37],
    ],
    [
        [0.52e-4, 8.34, 0.40, 143.4, 0.38],
        [2.67e-4, 8.95, 0.34, 132.9, 0.40],
        [1.10e-4, 5.67, 0.28, 147.9, 0.34],
    ],
    [
        [2.66e-4, 9.66, 0.45, 199.4, 0.34],
        [9.13e-4, 18.63, 0.42, 177.1, 0.35],
        [0.34e-4, 5.13, 0.62, 208.5, 0.33],
    ],
    [
        [0.15e-4, 8.08, 0.61, 146.6, 0.32],
        [2.00e-4, 22.13, 0.57, 135.1, 0.33],
        [0.02e-4, 6.72, 0.84, 198.3, 0.31],
    ],
];

/// The paper's Table I (GP): for `s_grad` 0.05, 0.1, 0.2 the rows SDDC_inv, SDDC_inv,swept,
/// SDC_inv, SDC_inv,swept with MJ, RFC, VM, DTWD, D_min.
pub const PAPER_TABLE_I: [(f64, [[f64; 5]; 4]); 3] = [
    (
        0.05,
        [
            [0.74e-4, 10.19, 0.49, 123.8, 0.28],
            [0.69e-4, 3.80, 0.42, 84.9, 0.29],
            [5.08e-4, 23.58, 0.20, 104.1, 0.35],
            [3.93e-4, 21.26, 0.15, 99.9, 0.34],
        ],
    ),
    (
        0.1,
        [
            [0.62e-4, 8.80, 0.57, 184.2, 0.31],
            [0.62e-4, 3.75, 0.54, 127.8, 0.32],
            [4.81e-4, 15.50, 0.26, 163.4, 0.42],
            [3.25e-4, 12.59, 0.20, 149.9, 0.41],
        ],
    ),
    (
        0.2,
        [
            [0.56e-4, 8.14, 0.69, 288.5, 0.34],
            [0.62e-4, 3.99, 0.70, 177.2, 0.35],
            [3.81e-4, 8.58, 0.36, 269.6, 0.53],
            [3.33e-4, 5.99, 0.29, 238.6, 0.52],
        ],
    ),
];

fn cell(ours: Option<f64>, paper: Option<f64>) -> String {
    let fmt = |v: f64| {
        if v != 0.0 && v.abs() < 0.01 {
            format!("{v:.2e}")
        } else {
            format!("{v:.2}")
        }
    };
    match (ours, paper) {
        (Some(o), Some(p)) => format!("{} ({})", fmt(o), fmt(p)),
        (Some(o), None) => fmt(o),
        (None, Some(p)) => format!("– ({})", fmt(p)),
        (None, None) => "–".into(),
    }
}

/// The group size, with the jobs that could not run.
fn count_cell(a: &Aggregate) -> String {
    if a.errors > 0 {
        format!("{} ({} failed to run)", a.count, a.errors)
    } else {
        a.count.to_string()
    }
}

fn metrics_of(a: &Aggregate) -> [f64; 5] {
    [a.mj, a.rfc, a.vm, a.dtwd, a.dmin]
}

/// The Markdown tables of a set of results (see [`tables_from_groups`]).
pub fn tables_markdown(results: &[JobResult]) -> String {
    tables_from_groups(&group_results(results))
}

/// The Markdown tables of a set of result groups: Table II (every row × field kind, Convex,
/// default `s_grad`), Table I (the SDT rows on GP over `s_grad`), the flow solvers where more
/// than Convex ran, the per-obstacle success and stuck fractions (the arc's failure) and, over
/// several shapes, the success per shape; each cell "ours (paper)".
pub fn tables_from_groups(groups_in: &[Group]) -> String {
    let mut md = String::new();
    // The paper's tables are over single obstacles; the two-circle scene has its own.
    let single: Vec<&Group> = groups_in.iter().filter(|g| g.obstacles == 1).collect();
    let all = &single[..];
    let groups = |variant: TableRow, sdf: SdfKind, s_grad: Option<f64>| {
        all.iter().copied().filter(move |g| {
            g.variant == variant
                && g.sdf == sdf
                && g.solver == SolverKind::Convex
                && g.s_grad == s_grad
        })
    };
    let count: usize = groups_in.iter().map(|g| g.sums.count).sum();
    let shapes: std::collections::BTreeSet<&str> =
        groups_in.iter().map(|g| g.shape.as_str()).collect();
    let shape_count = shapes.len();
    md.push_str(&format!(
        "{count} rollouts over {shape_count} shape(s) ({}). Cells: ours (paper). Ours in scene units, the \
         shape spanning {SCENE_EXTENT} (decision 0009): DTWD and D_min in scene units, RFC in \
         1/scene unit, MJ in scene units/s² (second derivatives). The paper's are in its own \
         normalised units (its MJ evidently per squared sample interval): compare rankings and \
         ratios, not absolute values. Success: collision-free by the exact obstacle and at the \
         goal (1 % of the extent); collision-free: by the exact obstacle, at the goal or not; \
         stuck: not at rest at the method's own equilibrium by the end \
         of the horizon (in front of the obstacle, or still moving); off goal: at rest at its \
         equilibrium, which is not the goal; saturated: at least one step at the speed limit.\n\n",
        shapes.iter().copied().collect::<Vec<_>>().join(", ")
    ));
    md.push_str("## Table II: methods × distance fields (Convex flow, default s_grad)\n\n");
    let kinds = [SdfKind::Gp, SdfKind::Mlp, SdfKind::Bp];
    md.push_str(
        "| method | field | n | MJ | RFC | VM | DTWD | D_min | success | collision-free | stuck | off goal | saturated |\n",
    );
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    // One line: label, field, count, the five metrics with the paper's values, the rates.
    let row_line = |variant: TableRow, kind: SdfKind, paper: Option<[f64; 5]>| {
        let ours = aggregate_groups(groups(variant, kind, None));
        let values = ours.as_ref().map(metrics_of);
        let mut line = format!(
            "| {} | {} | {} |",
            variant.label(),
            kind.name(),
            ours.as_ref().map_or("0".into(), count_cell)
        );
        for i in 0..5 {
            line.push_str(&format!(
                " {} |",
                cell(values.map(|v| v[i]), paper.map(|p| p[i]))
            ));
        }
        let pct = |f: fn(&Aggregate) -> f64| {
            ours.as_ref()
                .map_or("–".into(), |a| format!("{:.1} %", 100.0 * f(a)))
        };
        line.push_str(&format!(
            " {} | {} | {} | {} | {} |\n",
            pct(|a| a.success),
            pct(|a| a.collision_free),
            pct(|a| a.stuck),
            pct(|a| a.off_goal),
            pct(|a| a.saturated),
        ));
        (line, ours.is_some())
    };
    for (row, variant) in TABLE_II.iter().enumerate() {
        for (col, kind) in kinds.iter().enumerate() {
            // A field kind that ran for no method at all has no rows.
            if all.iter().any(|g| g.sdf == *kind) {
                md.push_str(&row_line(*variant, *kind, Some(PAPER_TABLE_II[row][col])).0);
            }
        }
    }
    // DT on the Hilbert map (the paper has no such row), where it ran.
    let dt = TableRow {
        method: Method::Dt,
        swept: false,
        support: false,
    };
    if let (line, true) = row_line(dt, SdfKind::Hm, None) {
        md.push_str(&line);
    }
    // The compact-support rows (not in the paper), where they ran.
    for variant in SUPPORT_ROWS {
        for kind in kinds {
            if let (line, true) = row_line(variant, kind, None) {
                md.push_str(&line);
            }
        }
    }
    // Table I where the gains were swept.
    if all.iter().any(|g| g.s_grad.is_some()) {
        md.push_str("\n## Table I: s_grad (GP, Convex)\n\n");
        md.push_str("| s_grad | method | n | MJ | RFC | VM | DTWD | D_min | success |\n");
        md.push_str("|---|---|---|---|---|---|---|---|---|\n");
        for (s, rows) in PAPER_TABLE_I {
            for (i, variant) in TABLE_II[..4].iter().enumerate() {
                // The method's default gain is stored as `None`.
                let default = if variant.method == Method::Sddc {
                    0.05
                } else {
                    0.1
                };
                let key = if (s - default).abs() < 1e-12 {
                    None
                } else {
                    Some(s)
                };
                let ours = aggregate_groups(groups(*variant, SdfKind::Gp, key));
                let values = ours.as_ref().map(metrics_of);
                let mut line = format!(
                    "| {s} | {} | {} |",
                    variant.label(),
                    ours.as_ref().map_or("0".into(), count_cell)
                );
                for (k, p) in rows[i].iter().enumerate() {
                    line.push_str(&format!(" {} |", cell(values.map(|v| v[k]), Some(*p))));
                }
                line.push_str(&format!(
                    " {} |\n",
                    ours.as_ref()
                        .map_or("–".into(), |a| format!("{:.1} %", 100.0 * a.success))
                ));
                md.push_str(&line);
            }
        }
    }
    // The flow solvers, where other ones than Convex ran.
    let solvers: Vec<SolverKind> = [SolverKind::Convex, SolverKind::Euler, SolverKind::Rk4]
        .into_iter()
        .filter(|s| all.iter().any(|g| g.solver == *s))
        .collect();
    if solvers.len() > 1 {
        md.push_str("\n## Flow solvers (GP, default s_grad, 10 steps for Euler and RK4)\n\n");
        md.push_str(
            "| method | solver | n | MJ | RFC | VM | DTWD | D_min | success | stuck | saturated |\n",
        );
        md.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
        for variant in &TABLE_II[..6] {
            for &solver in &solvers {
                let a = aggregate_groups(all.iter().copied().filter(|g| {
                    g.variant == *variant
                        && g.sdf == SdfKind::Gp
                        && g.solver == solver
                        && g.s_grad.is_none()
                }));
                if let Some(a) = a {
                    md.push_str(&format!(
                        "| {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} % | {:.1} % | {:.1} % |\n",
                        variant.label(),
                        solver.name(),
                        count_cell(&a),
                        a.mj,
                        a.rfc,
                        a.vm,
                        a.dtwd,
                        a.dmin,
                        100.0 * a.success,
                        100.0 * a.stuck,
                        100.0 * a.saturated
                    ));
                }
            }
        }
    }
    md.push_str(
        "\n## Per obstacle (GP, Convex, default s_grad): success, stuck, at an equilibrium off the goal\n\n",
    );
    md.push_str("| method | circle | box | triangle | arc |\n|---|---|---|---|---|\n");
    let ran = |v: &TableRow| all.iter().any(|g| g.variant == *v && g.sdf == SdfKind::Gp);
    for variant in TABLE_II
        .into_iter()
        .chain(SUPPORT_ROWS.into_iter().filter(ran))
    {
        let mut line = format!("| {} |", variant.label());
        for kind in scenario::obstacles::ALL_OBSTACLES {
            let a =
                aggregate_groups(groups(variant, SdfKind::Gp, None).filter(|g| g.obstacle == kind));
            line.push_str(&match a {
                Some(a) => format!(
                    " {:.0} % ok, {:.0} % stuck, {:.0} % off goal |",
                    100.0 * a.success,
                    100.0 * a.stuck,
                    100.0 * a.off_goal
                ),
                None => " – |".into(),
            });
        }
        md.push_str(&line);
        md.push('\n');
    }
    let two: Vec<&Group> = groups_in.iter().filter(|g| g.obstacles == 2).collect();
    if !two.is_empty() {
        let on: std::collections::BTreeSet<&str> = two.iter().map(|g| g.shape.as_str()).collect();
        md.push_str(&format!(
            "\n## Two circles (Fig. 14; Convex, default s_grad) on {}\n\n",
            on.into_iter().collect::<Vec<_>>().join(", ")
        ));
        md.push_str(
            "| method | field | n | VM | DTWD | D_min | success | collision-free | stuck | saturated |\n",
        );
        md.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
        for kind in [SdfKind::Gp, SdfKind::Mlp, SdfKind::Bp, SdfKind::Hm] {
            for variant in TABLE_II {
                let a = aggregate_groups(two.iter().copied().filter(|g| {
                    g.variant == variant
                        && g.sdf == kind
                        && g.solver == SolverKind::Convex
                        && g.s_grad.is_none()
                }));
                if let Some(a) = a {
                    md.push_str(&format!(
                        "| {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.1} % | {:.1} % | {:.1} % | {:.1} % |\n",
                        variant.label(),
                        kind.name(),
                        count_cell(&a),
                        a.vm,
                        a.dtwd,
                        a.dmin,
                        100.0 * a.success,
                        100.0 * a.collision_free,
                        100.0 * a.stuck,
                        100.0 * a.saturated
                    ));
                }
            }
        }
    }
    if shape_count > 1 {
        md.push_str(
            "\n## Per shape (GP, Convex, default s_grad, all obstacles): success (collision-free, stuck)\n\n",
        );
        md.push_str("| shape | n |");
        for v in TABLE_II {
            md.push_str(&format!(" {} |", v.label()));
        }
        md.push_str("\n|---|---|");
        md.push_str(&"---|".repeat(TABLE_II.len()));
        md.push('\n');
        for shape in &shapes {
            let of = |v: TableRow| {
                aggregate_groups(groups(v, SdfKind::Gp, None).filter(|g| g.shape == *shape))
            };
            let n = of(TABLE_II[0]).map_or(0, |a| a.count);
            let mut line = format!("| {shape} | {n} |");
            for v in TABLE_II {
                line.push_str(&match of(v) {
                    Some(a) => format!(
                        " {:.0} % ({:.0} %, {:.0} %) |",
                        100.0 * a.success,
                        100.0 * a.collision_free,
                        100.0 * a.stuck
                    ),
                    None => " – |".into(),
                });
            }
            md.push_str(&line);
            md.push('\n');
        }
    }
    md
}

/// The study's `figures/metrics.svg`: the Table II means (GP, BP, MLP where present; single
/// obstacles) as grouped bars, one panel per metric and one for the success rate ("sw": with the
/// swept factor).
pub fn metrics_figure(results: &[JobResult]) -> Result<String> {
    let kinds: Vec<SdfKind> = [SdfKind::Gp, SdfKind::Bp, SdfKind::Mlp]
        .into_iter()
        .filter(|k| results.iter().any(|r| r.job.sdf == *k))
        .collect();
    // Short labels that fit under the bars.
    let categories: Vec<String> = TABLE_II
        .iter()
        .map(|v| match (v.method, v.swept) {
            (Method::Mm | Method::Arpf, _) => v.method.label().to_string(),
            (m, true) => format!("{} sw", m.label()),
            (m, false) => m.label().to_string(),
        })
        .collect();
    let series: Vec<String> = kinds.iter().map(|k| k.name().to_uppercase()).collect();
    let means: Vec<Vec<Option<Aggregate>>> = kinds
        .iter()
        .map(|k| {
            TABLE_II
                .iter()
                .map(|v| {
                    aggregate(results.iter().filter(|r| {
                        r.job.placement.second.is_none()
                            && r.job.variant == *v
                            && r.job.sdf == *k
                            && r.job.solver == SolverKind::Convex
                            && r.job.s_grad.is_none()
                    }))
                })
                .collect()
        })
        .collect();
    let panel = |title: &str, f: fn(&Aggregate) -> f64| {
        (
            title.to_string(),
            means
                .iter()
                .map(|row| row.iter().map(|a| a.as_ref().map_or(f64::NAN, f)).collect())
                .collect::<Vec<Vec<f64>>>(),
        )
    };
    let panels = [
        panel("MJ [scene units/s²]", |a| a.mj),
        panel("RFC [1/scene unit]", |a| a.rfc),
        panel("VM [rad]", |a| a.vm),
        panel("DTWD [scene units]", |a| a.dtwd),
        panel("D_min [scene units]", |a| a.dmin),
        panel("success [fraction]", |a| a.success),
    ];
    crate::plot::bars_svg(&categories, &series, &panels)
}
