//! The robot study's tables: per task, obstacle and method, the share of successful and
//! collision-free rollouts with Wilson's 95 % intervals, and the means of the ground-truth
//! clearance, the goal error and the path's distance from the demonstration with Student's
//! 95 % intervals.

use std::collections::BTreeMap;
use std::fmt::Write;

/// One rollout as the tables read it.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The task.
    pub task: String,
    /// The method's name.
    pub method: String,
    /// The robot field of the avoidance (`rdf`, `cdf`).
    pub field: String,
    /// Whether the held object's field was part of the avoidance's robot field.
    pub attached: bool,
    /// The flow's solver.
    pub solver: String,
    /// Nearest point first instead of every point.
    pub nearest_first: bool,
    /// The ideal tracker instead of the impedance one.
    pub ideal_tracker: bool,
    /// The exact surface-sampled cloud instead of the camera's.
    pub exact_cloud: bool,
    /// The barrier with a compact support.
    pub support: bool,
    /// The ill-conditioned fallback tapered with the support (it keeps the approach where
    /// the barrier is cut off).
    pub tapered_fallback: bool,
    /// A chain's rollout that started each skill on an empty map.
    pub fresh_map: bool,
    /// The stack of cups on the path (its index among the task's placements), if any.
    pub placement: Option<usize>,
    /// At the goal in time and collision-free.
    pub success: bool,
    /// `Γ_true > 0` throughout.
    pub collision_free: bool,
    /// At the goal in time.
    pub reached: bool,
    /// The smallest `Γ_true` (m).
    pub d_min_true: f64,
    /// The TCP's distance from the goal at the end (m).
    pub goal_error_m: f64,
    /// DTWD per point against the first demonstration (m).
    pub dtwd_demo_m: f64,
    /// RFC (31) of the TCP against the skill alone (1/m).
    pub rfc: Option<f64>,
    /// MJ (60) of the TCP against the skill alone (m/s²).
    pub mj: Option<f64>,
    /// VM (32) in joint space (rad).
    pub vm: Option<f64>,
    /// Duration (s).
    pub duration_s: f64,
    /// The share of its control cycles in which a step fell back (ill-conditioned or folded
    /// flow Jacobian, inside the barrier, the flow at the barrier).
    pub fallback_share: f64,
    /// How a body the hand turned ended (OPEN DOOR's door), if it turned one.
    pub followed: Option<FollowedEnd>,
}

/// How a body the hand turned ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FollowedEnd {
    /// The hand let go at the let-go angle (the task done).
    pub released: bool,
    /// The grip slipped before that.
    pub slipped: bool,
}

/// Wilson's score interval (95 %) of `k` successes in `n` trials, as fractions; `(0, 1)` for
/// no trials.
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (z, n_f) = (1.959_963_984_540_054, n as f64);
    let p = k as f64 / n_f;
    let denom = 1.0 + z * z / n_f;
    let centre = (p + z * z / (2.0 * n_f)) / denom;
    let half = z * (p * (1.0 - p) / n_f + z * z / (4.0 * n_f * n_f)).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Student's t quantile at 97.5 % for `df` degrees of freedom (a table to 30, then the
/// normal's 1.96).
pub fn t_975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::INFINITY,
        1..=30 => T[df - 1],
        _ => 1.96,
    }
}

/// The mean of the finite `values` and the half-width of its 95 % interval (`∞` for fewer
/// than two); `None` without a finite value.
pub fn mean_interval(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return Some((mean, f64::INFINITY));
    }
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    Some((mean, t_975(v.len() - 1) * (var / n).sqrt()))
}

/// `k/n` with its share and Wilson's interval, in percent.
pub(crate) fn rate(k: usize, n: usize) -> String {
    let (lo, hi) = wilson(k, n);
    format!(
        "{k}/{n} ({:.0} %, {:.0}–{:.0})",
        100.0 * k as f64 / n.max(1) as f64,
        100.0 * lo,
        100.0 * hi
    )
}

fn mean_mm(values: impl IntoIterator<Item = f64>) -> String {
    match mean_interval(values) {
        Some((m, h)) if h.is_finite() => format!("{:.1} ± {:.1}", 1e3 * m, 1e3 * h),
        Some((m, _)) => format!("{:.1}", 1e3 * m),
        None => "—".into(),
    }
}

fn mean_plain(values: impl IntoIterator<Item = f64>, digits: usize) -> String {
    match mean_interval(values) {
        Some((m, h)) if h.is_finite() => format!("{m:.digits$} ± {h:.digits$}"),
        Some((m, _)) => format!("{m:.digits$}"),
        None => "—".into(),
    }
}

/// What a table's line is: method, field, attachment, solver, nearest point first, ideal
/// tracker, exact cloud, support, tapered fallback, fresh map.
type Variant = (
    String,
    String,
    bool,
    String,
    bool,
    bool,
    bool,
    bool,
    bool,
    bool,
);

/// A table's rollouts by variant.
type Methods<'a> = BTreeMap<Variant, Vec<&'a Row>>;

/// The Markdown tables of `rows`: one per task and obstacle setting, a line per method and
/// attachment.
pub fn tables_markdown(rows: &[Row]) -> String {
    let mut groups: BTreeMap<(String, bool), Methods> = BTreeMap::new();
    for r in rows {
        groups
            .entry((r.task.clone(), r.placement.is_some()))
            .or_default()
            .entry((
                r.method.clone(),
                r.field.clone(),
                r.attached,
                r.solver.clone(),
                r.nearest_first,
                r.ideal_tracker,
                r.exact_cloud,
                r.support,
                r.tapered_fallback,
                r.fresh_map,
            ))
            .or_default()
            .push(r);
    }
    let mut out = String::new();
    for ((task, obstacle), methods) in &groups {
        let _ = writeln!(
            out,
            "## {task}, {}\n",
            if *obstacle {
                "a stack of cups on the path"
            } else {
                "the kitchen alone"
            }
        );
        out.push_str(
            "| method | robot field | held object's field | flow | cloud | tracker | rollouts | success (95 % interval) | collision-free | at the goal | D_min true (mm) | goal error (mm) | DTWD to the demonstration (mm/point) | RFC (1/m) | MJ (m/s²) | VM (rad) | duration (s) | cycles fallen back (%) |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for (
            (method, field, attached, solver, nearest, ideal, exact, support, tapered, fresh),
            rs,
        ) in methods
        {
            let n = rs.len();
            let count = |f: fn(&Row) -> bool| rs.iter().filter(|r| f(r)).count();
            // The skill alone and the modulations have no flow.
            let flow = match (["skill", "mm", "arpf"].contains(&method.as_str()), *support) {
                (true, _) => "—".to_string(),
                (false, true) => format!("{solver}, support"),
                (false, false) => solver.clone(),
            } + if *tapered { ", tapered fallback" } else { "" };
            let cloud = format!(
                "{}{}",
                match (method.as_str(), *exact, *nearest) {
                    ("skill", _, _) => "—",
                    (_, true, true) => "exact, nearest point",
                    (_, true, false) => "exact, every point",
                    (_, false, true) => "nearest point",
                    (_, false, false) => "every point",
                },
                if *fresh {
                    ", fresh map at each skill"
                } else {
                    ""
                }
            );
            let fallback = mean_interval(rs.iter().map(|r| 100.0 * r.fallback_share))
                .map_or("—".into(), |(m, _)| format!("{m:.0}"));
            let duration = mean_interval(rs.iter().map(|r| r.duration_s))
                .map_or("—".into(), |(m, _)| format!("{m:.1}"));
            let _ = writeln!(
                out,
                "| {method} | {} | {} | {} | {} | {} | {n} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {duration} | {fallback} |",
                if method == "skill" {
                    "—"
                } else {
                    field.as_str()
                },
                if method == "skill" {
                    "—"
                } else if *attached {
                    "on"
                } else {
                    "off"
                },
                flow,
                cloud,
                if *ideal { "ideal" } else { "impedance" },
                rate(count(|r| r.success), n),
                rate(count(|r| r.collision_free), n),
                rate(count(|r| r.reached), n),
                mean_mm(rs.iter().map(|r| r.d_min_true)),
                mean_mm(rs.iter().map(|r| r.goal_error_m)),
                mean_mm(rs.iter().map(|r| r.dtwd_demo_m)),
                mean_plain(rs.iter().filter_map(|r| r.rfc), 1),
                mean_plain(rs.iter().filter_map(|r| r.mj), 2),
                mean_plain(rs.iter().filter_map(|r| r.vm), 3),
            );
        }
        out.push('\n');
    }
    out
}

/// One stage of the control loop, timed over a rollout's cycles (ms).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StageTime {
    /// What was timed.
    pub stage: String,
    /// Median over the cycles.
    pub median_ms: f64,
    /// 95th percentile.
    pub p95_ms: f64,
    /// Largest.
    pub max_ms: f64,
}

impl StageTime {
    /// The stage's statistics over `values` (ms; `NaN`s for none).
    pub fn of(stage: &str, values: &[f64]) -> Self {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| {
            if v.is_empty() {
                f64::NAN
            } else {
                v[((v.len() - 1) as f64 * q).round() as usize]
            }
        };
        Self {
            stage: stage.into(),
            median_ms: at(0.5),
            p95_ms: at(0.95),
            max_ms: at(1.0),
        }
    }
}

/// A rollout's loop timed on one core.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoopTiming {
    /// The rollout.
    pub rollout: String,
    /// Cycles timed.
    pub cycles: usize,
    /// The largest avoidance cloud (points).
    pub max_cloud: usize,
    /// Per stage, the total last.
    pub stages: Vec<StageTime>,
    /// Every cycle's stages in order, so an outlier can be found in its rollout (empty in
    /// reports written before they were kept).
    #[serde(default)]
    pub per_cycle: Vec<CycleTimes>,
}

/// One cycle of a timed loop: each stage's time (ms) and the avoidance cloud's size.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CycleTimes {
    /// The cycle's start in the rollout (s).
    pub t: f64,
    /// Rendering the camera frame.
    pub frame_ms: f64,
    /// Filtering the frame with the robot field and merging it into the map.
    pub filter_merge_ms: f64,
    /// The avoidance cloud out of the map (and nearest point first's tree).
    pub cloud_ms: f64,
    /// The skill bent over the period.
    pub control_ms: f64,
    /// Points in the avoidance cloud.
    pub cloud_points: usize,
}

/// One push and the recovery from it, as the tables read it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RecoveryRow {
    /// What the push was.
    pub push: String,
    /// When (s).
    pub at_s: f64,
    /// Joint-space distance to the unpushed rollout just after it (rad).
    pub joint_distance: f64,
    /// TCP distance just after it (m).
    pub tcp_distance: f64,
    /// The measured contraction rate (1/s).
    pub measured_rate: Option<f64>,
    /// Time back within 1 cm (s).
    pub back_within_1cm_s: Option<f64>,
    /// The smallest `Γ_true` during the recovery (m).
    pub d_min_true: f64,
}

/// A perturbed rollout against its unperturbed twin.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PerturbationReport {
    /// The skill.
    pub skill: String,
    /// The method.
    pub method: String,
    /// The skill's claimed contraction rate (1/s, in its own metric).
    pub claimed_rate: Option<f64>,
    /// One per push.
    pub recoveries: Vec<RecoveryRow>,
    /// Whether the pushed rollout reached the goal (1 cm, 5°) in the end.
    pub reached: bool,
    /// Its TCP's distance (m) from the unpushed rollout's at its end.
    pub final_tcp_distance: f64,
    /// The unpushed rollout's duration (s) and the pushed one's.
    pub durations_s: [f64; 2],
}

/// The perturbation table: one line per push.
pub fn perturbation_markdown(reports: &[PerturbationReport]) -> String {
    let mut out = String::from(
        "## Perturbation recovery (Fig. 12 and 15)\n\n\
         | skill | method | push | at (s) | joint distance after (rad) | TCP distance after (mm) | measured rate (1/s) | claimed rate (1/s) | back within 1 cm (s) | D_min true during recovery (mm) | reached the goal | TCP distance at the end (mm) | durations unpushed / pushed (s) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let opt = |v: Option<f64>, d: usize| v.map_or("—".into(), |x| format!("{x:.d$}"));
    for r in reports {
        for c in &r.recoveries {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {:.1} | {:.3} | {:.1} | {} | {} | {} | {:.1} | {} | {:.1} | {:.1} / {:.1} |",
                r.skill,
                r.method,
                c.push,
                c.at_s,
                c.joint_distance,
                1e3 * c.tcp_distance,
                opt(c.measured_rate, 2),
                opt(r.claimed_rate, 2),
                opt(c.back_within_1cm_s, 1),
                1e3 * c.d_min_true,
                if r.reached { "yes" } else { "no" },
                1e3 * r.final_tcp_distance,
                r.durations_s[0],
                r.durations_s[1]
            );
        }
    }
    out.push('\n');
    out
}

/// The loop's timings with the machine they were taken on.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoopReport {
    /// The CPU.
    pub machine: String,
    /// The rollouts timed.
    pub timings: Vec<LoopTiming>,
}

/// The loop budget's Markdown: per rollout, each stage against the paper's 200 ms period and
/// the 20 ms target.
pub fn loop_markdown(timings: &[LoopTiming], machine: &str) -> String {
    let mut out = format!(
        "## The perception and control loop on one core ({machine})\n\n\
         The paper's loop runs at 5 Hz (200 ms); the target is 20 ms a cycle. Wall-clock times \
         of one rollout's cycles, one thread.\n\n"
    );
    for t in timings {
        let _ = writeln!(
            out,
            "### {}\n\n{} cycles, up to {} points in the avoidance cloud.\n\n\
             | stage | median (ms) | 95 % (ms) | largest (ms) |\n|---|---|---|---|",
            t.rollout, t.cycles, t.max_cloud
        );
        for s in &t.stages {
            let _ = writeln!(
                out,
                "| {} | {:.2} | {:.2} | {:.2} |",
                s.stage, s.median_ms, s.p95_ms, s.max_ms
            );
        }
        if let Some(total) = t.stages.last() {
            let _ = writeln!(
                out,
                "\nWithin 20 ms at the 95th percentile: **{}**; within 200 ms at the largest: **{}**.\n",
                if total.p95_ms <= 20.0 { "yes" } else { "no" },
                if total.max_ms <= 200.0 { "yes" } else { "no" }
            );
        }
    }
    out
}

/// A row for the tables' tests: SDDC with the support over the robot field with the
/// object's field, at stack 0, a success 1 cm clear.
#[cfg(test)]
pub(crate) fn sample_row() -> Row {
    Row {
        task: "task".into(),
        method: "sddc".into(),
        field: "rdf".into(),
        attached: true,
        solver: "convex".into(),
        nearest_first: false,
        ideal_tracker: false,
        exact_cloud: false,
        support: true,
        tapered_fallback: false,
        fresh_map: false,
        placement: Some(0),
        success: true,
        collision_free: true,
        reached: true,
        d_min_true: 0.01,
        goal_error_m: 0.005,
        dtwd_demo_m: 0.02,
        rfc: None,
        mj: None,
        vm: None,
        duration_s: 10.0,
        fallback_share: 0.0,
        followed: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_its_closed_form_at_known_points() {
        // 0 of 10: the upper end is z²/(n + z²).
        let z2 = 1.959_963_984_540_054f64.powi(2);
        let (lo, hi) = wilson(0, 10);
        assert_eq!(lo, 0.0);
        assert!((hi - z2 / (10.0 + z2)).abs() < 1e-12);
        // Symmetric about one half for k = n/2.
        let (lo, hi) = wilson(20, 40);
        assert!((lo + hi - 1.0).abs() < 1e-12);
        // 40 of 40: the lower end is n/(n + z²).
        let (lo, _) = wilson(40, 40);
        assert!((lo - 40.0 / (40.0 + z2)).abs() < 1e-12);
    }

    #[test]
    fn the_mean_interval_is_students() {
        let (m, h) = mean_interval([1.0, 2.0, 3.0]).unwrap();
        assert_eq!(m, 2.0);
        // s = 1, n = 3, t(2) = 4.303.
        assert!((h - 4.303 / 3f64.sqrt()).abs() < 1e-12);
        assert!(mean_interval([f64::INFINITY]).is_none());
        assert_eq!(mean_interval([5.0]).unwrap().1, f64::INFINITY);
    }

    #[test]
    fn stage_times_are_order_statistics() {
        let s = StageTime::of("x", &[5.0, 1.0, 3.0, f64::NAN, 2.0, 4.0]);
        assert_eq!((s.median_ms, s.max_ms), (3.0, 5.0));
        assert_eq!(s.p95_ms, 5.0);
        assert!(StageTime::of("x", &[]).median_ms.is_nan());
    }

    #[test]
    fn the_support_the_tapered_fallback_and_a_fresh_map_are_lines_of_their_own() {
        let row = |support, fresh_map, fallback_share| Row {
            task: "chain".into(),
            support,
            fresh_map,
            fallback_share,
            ..sample_row()
        };
        let md = tables_markdown(&[
            row(true, false, 0.2),
            row(true, false, 0.4),
            row(true, true, 0.5),
            row(false, false, 0.0),
            Row {
                tapered_fallback: true,
                ..row(true, false, 0.1)
            },
        ]);
        let lines: Vec<&str> = md.lines().filter(|l| l.starts_with("| sddc")).collect();
        assert_eq!(lines.len(), 4, "{md}");
        let line = |flow: &str, cloud: &str| {
            lines
                .iter()
                .find(|l| l.contains(&format!("| {flow} | {cloud} |")))
                .unwrap_or_else(|| panic!("{flow}, {cloud}: {md}"))
                .to_string()
        };
        // Two rollouts at 20 % and 40 %: 30 % on their line.
        assert!(line("convex, support", "every point").ends_with("| 10.0 | 30 |"));
        assert!(
            line("convex, support", "every point, fresh map at each skill").ends_with("| 50 |")
        );
        assert!(line("convex", "every point").ends_with("| 0 |"));
        assert!(line("convex, support, tapered fallback", "every point").ends_with("| 10 |"));
    }
}
