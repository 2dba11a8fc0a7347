//! The committed LASA studies' pages: where each skill's results live and the Markdown that
//! `cargo xtask tables` renders from them.

use std::collections::BTreeMap;

use scenario::avoid::SdfKind;
use scenario::bench::{JobResult, TABLE_II};
use scenario::skill::SkillKind;

/// The groups of a run and the shapes it skipped (`DIR/groups.json`, and committed for the
/// many-shape run).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GroupSet {
    /// See [`crate::tables::group_results`].
    pub groups: Vec<crate::tables::Group>,
    /// Shapes without placements, with the reason.
    pub skipped: BTreeMap<String, String>,
}

/// Where one skill's committed LASA study lives: the results of the Sine grid and the groups
/// of the many-shape run (every rollout of 30 shapes would be ≈ 40 MB), and their renderings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Committed {
    /// The skill every method bent.
    pub skill: SkillKind,
    /// The Sine grid's results (`cargo xtask tables --from DIR`).
    pub results: &'static str,
    /// Their rendering.
    pub tables: &'static str,
    /// The many-shape run's groups (`cargo xtask tables --from-all DIR`).
    pub groups: &'static str,
    /// Their rendering.
    pub all_tables: &'static str,
}

/// The committed study of `skill`: the NCDS's under the original names, the flow skill's
/// beside them.
pub fn committed(skill: SkillKind) -> Committed {
    match skill {
        SkillKind::Ncds => Committed {
            skill,
            results: "docs/benchmarks/lasa-results.json",
            tables: "docs/benchmarks/lasa.md",
            groups: "docs/benchmarks/lasa-all-groups.json",
            all_tables: "docs/benchmarks/lasa-all.md",
        },
        SkillKind::Flow => Committed {
            skill,
            results: "docs/benchmarks/lasa-flow-results.json",
            tables: "docs/benchmarks/lasa-flow.md",
            groups: "docs/benchmarks/lasa-flow-all-groups.json",
            all_tables: "docs/benchmarks/lasa-flow-all.md",
        },
    }
}

/// The sentence each rendering opens with: which skill every method bends.
fn skill_sentence(skill: SkillKind) -> &'static str {
    match skill {
        SkillKind::Flow => {
            "The skill every method bends: the flow skill of `crates/skill-flow` \
             (contractive by construction in its own metric, decision 0018; its reproductions: \
             `docs/benchmarks/skill-flow-lasa.md`), `bench-lasa --skill flow`, the default."
        }
        SkillKind::Ncds => {
            "The skill every method bends: the paper's NCDS (`crates/ncds`; its \
             reproductions: `docs/benchmarks/ncds-lasa.md`), `bench-lasa --skill ncds`."
        }
    }
}

/// The Sine study's tables as rendered from a set of results.
pub fn render_doc(at: &Committed, results: &[JobResult]) -> String {
    format!(
        "# Benchmarks: the LASA study ({} skill)\n\n\
         Rendered by `cargo xtask tables` from `{}` (written by `cargo xtask \
         bench-lasa --out DIR` and copied with `cargo xtask tables --from DIR`); do not edit by \
         hand. {} Placements, jobs, the speed limit and the units: \
         `docs/decisions/0012-lasa-benchmark.md`; what agrees with the paper and what does \
         not: `docs/benchmarks/lasa-findings.md`; the paper's Tables III and IV (time per step \
         and per flow solver): `docs/benchmarks/timing.md` (`cargo xtask bench-timing`); the \
         same study over every LASA shape: `{}`.\n\n{}",
        at.skill.name(),
        at.results,
        skill_sentence(at.skill),
        at.all_tables,
        crate::tables::tables_markdown(results)
    )
}

/// The many-shape tables as rendered from the groups of a many-shape run.
pub fn render_all_doc(at: &Committed, set: &GroupSet) -> String {
    let groups = &set.groups;
    let skipped = if set.skipped.is_empty() {
        String::new()
    } else {
        let mut t = String::from("Skipped (no placement possible):");
        for (shape, reason) in &set.skipped {
            t.push_str(&format!(" {shape} ({reason});"));
        }
        t.pop();
        t.push_str(".\n\n");
        t
    };
    let placements = groups
        .iter()
        .filter(|g| g.variant == TABLE_II[0] && g.sdf == SdfKind::Gp && g.s_grad.is_none())
        .map(|g| g.sums.count)
        .max()
        .unwrap_or(0);
    format!(
        "# Benchmarks: the LASA study over every shape ({} skill)\n\n\
         Rendered by `cargo xtask tables` from `{}` (the sums of each group of \
         rollouts: shape × obstacle × method × field × solver × gain, written by `cargo xtask \
         bench-lasa --shapes all --out DIR` as `DIR/groups.json` and copied with `cargo xtask \
         tables --from-all DIR`); do not edit by hand. {} Up to {placements} placements per \
         obstacle and shape; the choices are those of the Sine study \
         (`{}`, `docs/decisions/0012-lasa-benchmark.md`); the reading: \
         `docs/benchmarks/lasa-findings.md`. The paper's values (in parentheses) are its Sine \
         figures, for scale only.\n\n{skipped}{}",
        at.skill.name(),
        at.groups,
        skill_sentence(at.skill),
        at.tables,
        crate::tables::tables_from_groups(groups)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The two skills' committed studies never share a file.
    #[test]
    fn each_skill_has_its_own_files() {
        let (f, n) = (committed(SkillKind::Flow), committed(SkillKind::Ncds));
        let files = |c: Committed| [c.results, c.tables, c.groups, c.all_tables];
        for a in files(f) {
            assert!(!files(n).contains(&a), "{a} is shared");
        }
    }
}
