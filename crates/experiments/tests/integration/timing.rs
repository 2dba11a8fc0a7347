//! The timing protocol of `bench-timing`: medians, pass counts, the paper's figures and ratios,
//! the rendered tables, and cells measured on a real rollout of the synthetic scenario.

use crate::common::synthetic;

use diffeo_flow::FlowSolver;
use experiments::timing::{self, LasaPath};
use reports::timing::TimingCell;
use scenario::avoid::{self, Method, SdfKind};
use scenario::obstacles::ObstacleKind;

#[test]
fn the_median_is_the_middle_value() {
    assert_eq!(reports::timing::median(&[3.0, 1.0, 2.0]), 2.0);
    assert_eq!(reports::timing::median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
    assert_eq!(reports::timing::median(&[7.0]), 7.0);
    assert!(reports::timing::median(&[]).is_nan());
    // An outlier does not move it.
    assert_eq!(reports::timing::median(&[1.0, 1.1, 1e9]), 1.1);
}

#[test]
fn every_pass_calls_the_path_once_per_item_plus_one_warm_up() {
    let mut calls = 0usize;
    let items = [1u32, 2, 3, 4];
    let us = timing::median_pass_us(&items, 5, |_| calls += 1).unwrap();
    assert_eq!(calls, 4 * 6);
    assert!(us.is_finite() && us >= 0.0);
    // A path that sleeps 200 µs per call is timed at ≥ 200 µs per call.
    let slow = timing::median_pass_us(&items[..2], 3, |_| {
        std::thread::sleep(std::time::Duration::from_micros(200))
    })
    .unwrap();
    assert!(slow >= 200.0, "{slow}");
    assert!(timing::median_pass_us::<u32>(&[], 3, |_| ()).is_err());
    assert!(timing::median_pass_us(&items, 0, |_| ()).is_err());
}

#[test]
fn cells_carry_the_papers_figure_and_the_speed_up() {
    let c = TimingCell::new(
        "III",
        "SDC",
        "GP",
        20.0,
        reports::timing::paper_table_iii(Method::Sdc, SdfKind::Gp),
    );
    assert_eq!(c.paper_ms, Some(2.2));
    assert!((c.ratio.unwrap() - 110.0).abs() < 1e-9);
    // The paper has no MM or ARPF figure on a Hilbert map.
    assert_eq!(
        reports::timing::paper_table_iii(Method::Mm, SdfKind::Hm),
        None
    );
    assert_eq!(
        reports::timing::paper_table_iii(Method::Arpf, SdfKind::Bp),
        Some(5.2)
    );
    assert_eq!(
        reports::timing::paper_table_iv(FlowSolver::Rk4 { steps: 10 }, SdfKind::Mlp),
        18.6
    );
    assert_eq!(
        reports::timing::solver_label(FlowSolver::Euler { steps: 10 }),
        "Euler-10"
    );
    let none = TimingCell::new("III", "MM", "HM", 5.0, None);
    assert_eq!(none.ratio, None);
    let json = serde_json::to_value(&c).unwrap();
    for key in ["table", "row", "column", "ours_us", "paper_ms", "ratio"] {
        assert!(json.get(key).is_some(), "{key}");
    }
}

#[test]
fn the_markdown_has_one_table_per_paper_table_with_every_cell() {
    let cells = vec![
        TimingCell::new("III", "SDC", "GP", 14.04, Some(2.2)),
        TimingCell::new("III", "SDC", "BP", 250.0, Some(9.0)),
        TimingCell::new("III", "MM", "GP", 12.0, Some(1.7)),
        TimingCell::new("IV", "flow, Convex", "GP", 1.5, Some(1.8)),
        TimingCell::new("IV", "flow, Convex", "BP", 0.0412, None),
    ];
    let md = reports::timing::markdown(&cells);
    assert_eq!(md.matches("### Table").count(), 2);
    assert!(md.contains("| | GP | BP |"), "{md}");
    assert!(
        md.contains("| SDC | 14.0 µs (2.2 ms, ×157) | 250 µs (9 ms, ×36) |"),
        "{md}"
    );
    // MM has no BP cell: the cell stays empty.
    assert!(md.contains("| MM | 12.0 µs (1.7 ms, ×142) | |"), "{md}");
    assert!(
        md.contains("| flow, Convex | 1.5 µs (1.8 ms, ×1200) |"),
        "{md}"
    );
}

#[test]
fn lasa_cells_run_on_the_states_of_a_real_rollout() {
    let (shape, skill) = (synthetic::shape(), synthetic::skill());
    let placement = timing::first_circle_placement(&shape, &skill, 0).unwrap();
    let states = timing::rollout_states(&shape, &skill, &placement).unwrap();
    assert!(states.len() > 10, "{}", states.len());
    assert!(states.iter().all(|z| z.iter().all(|v| v.is_finite())));
    let exact = avoid::canonical(SdfKind::Gp, ObstacleKind::Circle, None).unwrap();
    for (method, path) in [
        (Method::Sdc, LasaPath::Step),
        (Method::Sdc, LasaPath::LeanStep),
        (Method::Sdc, LasaPath::Flow),
        (Method::Sdc, LasaPath::Skill),
        (Method::Mm, LasaPath::Step),
    ] {
        let config = timing::cell_config(
            &placement,
            method,
            SdfKind::Gp,
            FlowSolver::Rk4 { steps: 10 },
        );
        assert_eq!(config.solver, avoid::SolverKind::Rk4);
        assert_eq!(config.flow_steps, 10);
        let us =
            timing::lasa_cell_us(&shape, &skill, &exact, &config, &states[..10], path, 2).unwrap();
        assert!(us.is_finite() && us > 0.0, "{method:?} {path:?}: {us}");
    }
}

#[test]
fn rounds_combine_cell_by_cell_by_their_median() {
    let round = |a: f64, b: f64| {
        vec![
            TimingCell::new("III", "SDC", "GP", a, Some(2.2)),
            TimingCell::new("III", "MM", "GP", b, None),
        ]
    };
    let c =
        reports::timing::combine_rounds(&[round(10.0, 5.0), round(40.0, 6.0), round(12.0, 7.0)])
            .unwrap();
    assert_eq!((c[0].ours_us, c[1].ours_us), (12.0, 6.0));
    assert!((c[0].ratio.unwrap() - 2200.0 / 12.0).abs() < 1e-9);
    assert_eq!(c[1].ratio, None);
    // Rounds that do not list the same cells are refused.
    let mut other = round(1.0, 1.0);
    other[1].row = "ARPF".into();
    assert!(reports::timing::combine_rounds(&[round(1.0, 1.0), other]).is_err());
    assert!(reports::timing::combine_rounds(&[round(1.0, 1.0), vec![]]).is_err());
    assert!(reports::timing::combine_rounds(&[]).is_err());
}
