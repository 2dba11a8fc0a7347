//! The study's plan: which jobs run over a shape's placements.

use anyhow::Result;
use formats::lasa::Shape;

use super::{Job, Placement, SUPPORT_ROWS, TABLE_II, TableRow, placements, two_circle_placements};
use crate::avoid::{Method, SdfKind, SolverKind};
use crate::obstacles::ALL_OBSTACLES;
use crate::skill::Skill;

/// The jobs of one shape: every Table II row over every requested field kind (DT alone over
/// the Hilbert map) and with `support_rows` the compact-support rows, the Table I gains for the SDT rows on GP,
/// all with the Convex flow; the other solvers' rows on GP; on two-circle placements the
/// Table II rows only.
pub fn plan(
    shape: &str,
    placements: &[Placement],
    kinds: &[SdfKind],
    solvers: &[SolverKind],
    quick: bool,
    support_rows: bool,
) -> Vec<Job> {
    let mut jobs = Vec::new();
    let job_with = |p: &Placement,
                    variant: TableRow,
                    sdf: SdfKind,
                    solver: SolverKind,
                    s_grad: Option<f64>| Job {
        shape: shape.to_string(),
        placement: *p,
        variant,
        sdf,
        solver,
        s_grad,
    };
    let job = |p: &Placement, variant: TableRow, sdf: SdfKind, s_grad: Option<f64>| {
        job_with(p, variant, sdf, SolverKind::Convex, s_grad)
    };
    for p in placements {
        for &k in kinds {
            if k == SdfKind::Hm {
                let dt = TableRow {
                    method: Method::Dt,
                    swept: false,
                    support: false,
                };
                jobs.push(job(p, dt, k, None));
                continue;
            }
            for v in TABLE_II {
                jobs.push(job(p, v, k, None));
            }
            // The compact-support rows, on single obstacles.
            if support_rows && p.second.is_none() {
                for v in SUPPORT_ROWS {
                    jobs.push(job(p, v, k, None));
                }
            }
        }
        // The two-circle scene: the Table II rows only.
        if p.second.is_some() {
            continue;
        }
        if !quick && kinds.contains(&SdfKind::Gp) {
            for v in &TABLE_II[..4] {
                let default: f64 = if v.method == Method::Sddc { 0.05 } else { 0.1 };
                for s in [0.05, 0.1, 0.2] {
                    if (s - default).abs() > 1e-12 {
                        jobs.push(job(p, *v, SdfKind::Gp, Some(s)));
                    }
                }
            }
        }
        // Other flow solvers: the six flow rows (SDDC, SDC, DT, each with and without the
        // swept factor) on the exact field.
        for &solver in solvers.iter().filter(|s| **s != SolverKind::Convex) {
            for v in &TABLE_II[..6] {
                jobs.push(job_with(p, *v, SdfKind::Gp, solver, None));
            }
        }
    }
    jobs
}

/// Every placement of one shape: each obstacle's ([`placements`]), then the two-circle scenes
/// ([`two_circle_placements`]) if asked for.
pub fn shape_placements(
    shape: &Shape,
    skill: &Skill<2>,
    count: usize,
    seed: u64,
    two_circles: bool,
) -> Result<Vec<Placement>> {
    let mut all = Vec::new();
    for obstacle in ALL_OBSTACLES {
        all.extend(placements(shape, skill, obstacle, count, seed)?);
    }
    if two_circles {
        all.extend(two_circle_placements(shape, skill, count, seed)?);
    }
    Ok(all)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::obstacles::ObstacleKind;

    /// With another solver than Convex, the six flow rows (each with and without the swept
    /// factor) run on the exact field with it, and nothing else does.
    #[test]
    fn other_solvers_run_the_six_flow_rows_on_the_exact_field() {
        let p = Placement {
            obstacle: ObstacleKind::Circle,
            index: 0,
            demo: 1,
            fraction: 0.5,
            center: [0.0, 0.0],
            size: 1.0,
            second: None,
        };
        let kinds = [SdfKind::Gp, SdfKind::Bp];
        let convex = plan("Sine", &[p], &kinds, &[SolverKind::Convex], true, false);
        let all = plan(
            "Sine",
            &[p],
            &kinds,
            &[SolverKind::Convex, SolverKind::Euler, SolverKind::Rk4],
            true,
            false,
        );
        assert_eq!(convex.len(), 16);
        assert_eq!(all.len(), 16 + 2 * 6);
        for solver in [SolverKind::Euler, SolverKind::Rk4] {
            let rows: Vec<TableRow> = all
                .iter()
                .filter(|j| j.solver == solver)
                .inspect(|j| assert_eq!(j.sdf, SdfKind::Gp))
                .map(|j| j.variant)
                .collect();
            assert_eq!(rows, TABLE_II[..6].to_vec());
            assert_eq!(rows.iter().filter(|v| v.swept).count(), 3);
        }
    }
}
