//! The robot study's chains skill by skill: per chain and variant, the chain in the kitchen
//! alone, its successes among the stacks with Wilson's 95 % interval, how many of each skill's
//! starts reached their goal and stayed collision-free (with the door's end where a skill turns
//! one), and the ground-truth clearance's mean and least.

use std::collections::BTreeMap;
use std::fmt::Write;

use crate::robot_study::{Row, mean_interval, rate};

/// A chain's skill (its rows' task is `"{chain} · {index} {skill}"`).
const SEPARATOR: &str = " · ";

/// What a chain table's line is, in the tables' order: the method (in [`METHOD_ORDER`]), the
/// flow's solver (Convex, Euler, RK4), the support before none, the removing fallback before
/// the tapered one, the map kept before a fresh one, then nearest point first, the exact
/// cloud, the object's field off, the ideal tracker and the field, each after the base; the
/// names last.
type Variant = (
    usize,
    usize,
    bool,
    bool,
    bool,
    bool,
    bool,
    bool,
    bool,
    String,
    String,
    String,
);

/// The methods in the order the tables list them; any other after them.
const METHOD_ORDER: [&str; 6] = ["sddc", "sdc", "mm", "arpf", "dt", "skill"];

/// The flow's solvers in the order the tables list them, with their printed names.
const SOLVERS: [(&str, &str); 3] = [("convex", "Convex"), ("euler", "Euler"), ("rk4", "RK4")];

fn variant(r: &Row) -> Variant {
    let method = METHOD_ORDER
        .iter()
        .position(|m| *m == r.method)
        .unwrap_or(METHOD_ORDER.len());
    let solver = SOLVERS
        .iter()
        .position(|(s, _)| *s == r.solver)
        .unwrap_or(SOLVERS.len());
    (
        method,
        solver,
        !r.support,
        r.tapered_fallback,
        r.fresh_map,
        r.nearest_first,
        r.exact_cloud,
        !r.attached,
        r.ideal_tracker,
        r.field.clone(),
        r.method.clone(),
        r.solver.clone(),
    )
}

/// The line's name: the method, then what differs from the study's base (Convex flow, every
/// point of the camera cloud, the robot field with the object's, the impedance tracker, the
/// map kept).
fn label(v: &Variant) -> String {
    let (_, _, no_support, tapered, fresh, nearest, exact, detached, ideal, field, method, solver) =
        v;
    if method == "skill" {
        return format!(
            "the skill alone{}",
            if *ideal { ", ideal tracker" } else { "" }
        );
    }
    let mut out = method.to_uppercase();
    if !["mm", "arpf"].contains(&method.as_str()) {
        let name = SOLVERS
            .iter()
            .find(|(s, _)| s == solver)
            .map_or(solver.as_str(), |(_, n)| n);
        let _ = write!(out, ", {name}");
    }
    for (on, what) in [
        (!*no_support, "support"),
        (*tapered, "tapered fallback"),
        (field != "rdf", field.as_str()),
        (*nearest, "nearest point first"),
        (*exact, "exact cloud"),
        (*detached, "no object's field"),
        (*ideal, "ideal tracker"),
        (*fresh, "fresh map"),
    ] {
        if on {
            let _ = write!(out, ", {what}");
        }
    }
    out
}

/// One chain's rollouts of one variant: the chain's row and its skills' by placement.
#[derive(Default)]
struct Runs<'a> {
    chains: BTreeMap<Option<usize>, &'a Row>,
    skills: BTreeMap<(Option<usize>, usize), &'a Row>,
}

/// The chains' tables of `rows`: one per chain (a task whose skills' rows are
/// `"{chain} · {index} {skill}"`), a line per variant; empty without chains.
pub fn chains_markdown(rows: &[Row]) -> String {
    // Per chain: its skills by index, and its rollouts by variant.
    type Chain<'a> = (BTreeMap<usize, String>, BTreeMap<Variant, Runs<'a>>);
    let mut chains: BTreeMap<String, Chain> = BTreeMap::new();
    for r in rows {
        if let Some((chain, skill)) = r.task.split_once(SEPARATOR)
            && let Some((index, name)) = skill.split_once(' ')
            && let Ok(index) = index.parse::<usize>()
        {
            let (skills, runs) = chains.entry(chain.to_string()).or_default();
            skills.insert(index, name.to_string());
            runs.entry(variant(r))
                .or_default()
                .skills
                .insert((r.placement, index), r);
        }
    }
    for r in rows {
        if let Some((_, runs)) = chains.get_mut(&r.task) {
            runs.entry(variant(r))
                .or_default()
                .chains
                .insert(r.placement, r);
        }
    }
    let mut out = String::new();
    for (chain, (skills, runs)) in &chains {
        let _ = writeln!(
            out,
            "## {chain}: the chains skill by skill\n\n\
             The kitchen alone, then the stacks of cups: the chains' successes, and per skill \
             how many of those that started it reached its goal and stayed collision-free.\n"
        );
        out.push_str("| row | kitchen alone | chains among the stacks |");
        for (i, name) in skills {
            let _ = write!(out, " {i} {name}: ok / collision-free of started |");
        }
        out.push_str(" D_min true (mm), mean / least |\n|---|---|---|");
        out.push_str(&"---|".repeat(skills.len() + 1));
        out.push('\n');
        for (v, run) in runs {
            let alone = match run.chains.get(&None) {
                None => "—".to_string(),
                Some(c) if c.success => "success".to_string(),
                Some(_) => {
                    let failed = skills
                        .iter()
                        .find(|(i, _)| run.skills.get(&(None, **i)).is_none_or(|s| !s.success));
                    match failed {
                        Some((i, name)) => format!("failure ({i} {name})"),
                        None => "failure".to_string(),
                    }
                }
            };
            let stacked: Vec<&Row> = run
                .chains
                .iter()
                .filter(|(p, _)| p.is_some())
                .map(|(_, r)| *r)
                .collect();
            let successes = stacked.iter().filter(|r| r.success).count();
            let _ = write!(
                out,
                "| {} | {alone} | {} |",
                label(v),
                rate(successes, stacked.len())
            );
            for i in skills.keys() {
                let started: Vec<&Row> = run
                    .skills
                    .iter()
                    .filter(|((p, k), _)| p.is_some() && k == i)
                    .map(|(_, r)| *r)
                    .collect();
                if started.is_empty() {
                    out.push_str(" |");
                    continue;
                }
                let count = |f: fn(&Row) -> bool| started.iter().filter(|r| f(r)).count();
                let _ = write!(
                    out,
                    " {} / {} of {}",
                    count(|r| r.success),
                    count(|r| r.collision_free),
                    started.len()
                );
                if started.iter().any(|r| r.followed.is_some()) {
                    let _ = write!(
                        out,
                        " (let go {}, slipped {})",
                        count(|r| r.followed.is_some_and(|f| f.released)),
                        count(|r| r.followed.is_some_and(|f| f.slipped))
                    );
                }
                out.push_str(" |");
            }
            let d = stacked.iter().map(|r| r.d_min_true);
            match mean_interval(d.clone()) {
                None => out.push_str(" — |\n"),
                Some((mean, _)) => {
                    let least = d.filter(|d| d.is_finite()).fold(f64::INFINITY, f64::min);
                    let _ = writeln!(out, " {:.1} / {:.1} |", 1e3 * mean, 1e3 * least);
                }
            }
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot_study::{FollowedEnd, sample_row};

    fn row(task: &str, method: &str, placement: Option<usize>, success: bool, d: f64) -> Row {
        Row {
            task: task.into(),
            method: method.into(),
            placement,
            success,
            collision_free: d > 0.0,
            reached: success,
            d_min_true: d,
            ..sample_row()
        }
    }

    #[test]
    fn a_chain_is_counted_skill_by_skill_among_the_stacks() {
        let (a, b) = ("x · 1 grasp", "x · 2 open");
        let door = |released| FollowedEnd {
            released,
            slipped: !released,
        };
        let mut rows = vec![
            // SDDC: the kitchen alone fails in its second skill; two of three stacks pass,
            // the third stops in the first skill.
            row("x", "sddc", None, false, 0.02),
            row(a, "sddc", None, true, 0.02),
            Row {
                followed: Some(door(false)),
                ..row(b, "sddc", None, false, 0.03)
            },
            row("x", "sddc", Some(3), false, -0.004),
            row(a, "sddc", Some(3), false, -0.004),
            // SDC with the Euler flow: one stack, passed.
            Row {
                solver: "euler".into(),
                ..row("x", "sdc", Some(1), true, 0.01)
            },
        ];
        for p in [1, 2] {
            rows.push(row("x", "sddc", Some(p), true, 0.01 * p as f64));
            rows.push(row(a, "sddc", Some(p), true, 0.01 * p as f64));
            rows.push(Row {
                followed: Some(door(true)),
                ..row(b, "sddc", Some(p), true, 0.01 * p as f64)
            });
        }
        // MM in the kitchen alone only, with no skill's row: failed at the first, no stacks.
        rows.push(Row {
            support: false,
            ..row("x", "mm", None, false, 0.0)
        });
        // A single skill's rows are no chain.
        rows.push(row("lone", "sddc", Some(1), true, 0.01));
        let md = chains_markdown(&rows);
        assert_eq!(md.matches("## ").count(), 1, "{md}");
        assert!(md.contains(
            "| row | kitchen alone | chains among the stacks | 1 grasp: ok / collision-free of started | 2 open: ok / collision-free of started | D_min true (mm), mean / least |"
        ));
        let line = |name: &str| {
            md.lines()
                .find(|l| l.starts_with(&format!("| {name} |")))
                .unwrap_or_else(|| panic!("{name}: {md}"))
                .to_string()
        };
        // Means of 10, 20 and −4 mm: 8.7; the least −4.0. Two of the three started the
        // second skill, both let the door go.
        assert_eq!(
            line("SDDC, Convex, support"),
            format!(
                "| SDDC, Convex, support | failure (2 open) | {} | 2 / 2 of 3 | 2 / 2 of 2 (let go 2, slipped 0) | 8.7 / -4.0 |",
                rate(2, 3)
            )
        );
        // SDDC is listed before SDC; SDC has no kitchen alone and never started skill 1 here.
        assert_eq!(
            line("SDC, Euler, support"),
            format!(
                "| SDC, Euler, support | — | {} | | | 10.0 / 10.0 |",
                rate(1, 1)
            )
        );
        assert!(md.find("| SDDC").unwrap() < md.find("| SDC").unwrap());
        assert_eq!(
            line("MM"),
            format!("| MM | failure (1 grasp) | {} | | | — |", rate(0, 0))
        );
        assert!(chains_markdown(&rows[rows.len() - 1..]).is_empty());
    }

    #[test]
    fn a_line_names_what_differs_from_the_base() {
        let base = row("x", "sddc", None, true, 0.01);
        let v = |r: &Row| label(&variant(r));
        assert_eq!(v(&base), "SDDC, Convex, support");
        let rk4 = Row {
            solver: "rk4".into(),
            ..base.clone()
        };
        assert_eq!(v(&rk4), "SDDC, RK4, support");
        // The base first, then what differs from it.
        assert!(variant(&base) < variant(&rk4));
        let r = Row {
            nearest_first: true,
            attached: false,
            fresh_map: true,
            support: false,
            ..base.clone()
        };
        assert_eq!(
            v(&r),
            "SDDC, Convex, nearest point first, no object's field, fresh map"
        );
        let mm = Row {
            method: "mm".into(),
            support: false,
            ..base.clone()
        };
        assert_eq!(v(&mm), "MM");
        let tapered = Row {
            tapered_fallback: true,
            nearest_first: true,
            ..base.clone()
        };
        assert_eq!(
            v(&tapered),
            "SDDC, Convex, support, tapered fallback, nearest point first"
        );
        // The removing fallback's line before the tapered one's.
        assert!(variant(&base) < variant(&tapered));
        let skill = Row {
            method: "skill".into(),
            ..base
        };
        assert_eq!(v(&skill), "the skill alone");
    }
}
