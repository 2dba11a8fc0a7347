//! The skill pipeline on the synthetic LASA-layout data with a tiny model: files, report, cache, plot.

use crate::common;

use experiments::lasa::LasaDataset;
use experiments::skill::{SkillConfig, run};
use scenario::skill::{demo_spread, extent};

fn tiny() -> SkillConfig {
    SkillConfig {
        train: ncds::TrainConfig {
            hidden: vec![12, 12],
            quadrature_nodes: 4,
            epochs: 3,
            batch_size: 500,
            resample: Some(200),
            ..Default::default()
        },
        audit_grid: 8,
        ..Default::default()
    }
}

#[test]
fn sine_trains_caches_reports_and_plots() {
    let shape = LasaDataset::open(&common::lasa_dir())
        .unwrap()
        .load("Sine")
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut epochs = 0;
    let first = run(&shape, &tiny(), dir.path(), &mut |_, _| epochs += 1).unwrap();
    assert_eq!(epochs, 3);
    let r = &first.report;
    assert!(!r.cache_hit && r.epochs == 3 && r.final_loss.is_finite());
    assert_eq!(r.reproductions.len(), 7);
    assert_eq!(first.rollouts.len(), 7);
    assert!(
        r.reproductions
            .iter()
            .all(|s| s.dtw_rel.is_finite() && s.end_rel.is_finite())
    );
    assert!(r.audit.grid_mean.is_finite() && r.audit.claimed_rate > 0.0);
    assert_eq!(r.loss_every_10_epochs.len(), 1);
    // The report's spread is a summary of the demonstrations' own nearest-neighbour spreads
    // (the synthetic Sine's starts differ by a few mm and degrees: about 2 % of its extent).
    let spread = demo_spread(&shape, &extent(&shape)).unwrap();
    let (lo, hi) = spread
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
    assert!(
        r.demo_spread >= lo && r.demo_spread <= hi && lo > 0.005 && hi < 0.05,
        "spread {} of {spread:?}",
        r.demo_spread
    );
    assert_eq!(spread.len(), 7);

    // Same config and data: the model comes from the cache, and the rollouts are identical.
    let second = run(&shape, &tiny(), dir.path(), &mut |_, _| {
        panic!("should not train")
    })
    .unwrap();
    assert!(second.report.cache_hit);
    assert_eq!(second.rollouts, first.rollouts);
    assert_eq!(second.report.final_loss, r.final_loss);
    // A different seed is a different model.
    let mut other = tiny();
    other.train.seed = 1;
    let third = run(&shape, &other, dir.path(), &mut |_, _| {}).unwrap();
    assert!(!third.report.cache_hit);

    let demos: Vec<&fields::Trajectory> = shape.demos.iter().map(|d| &d.trajectory).collect();
    let text =
        reports::plot::field_svg("Sine", &first.model, &r.extent, &demos, &first.rollouts).unwrap();
    assert!(text.starts_with("<svg") && text.contains("polyline") && text.len() > 10_000);
    let csv = reports::skill::reproductions_csv(&first.rollouts);
    assert!(csv.starts_with("demo,t,x0,x1\n1,0,"));
}

#[test]
fn epochs_to_within_finds_the_last_window_outside_the_band() {
    use reports::skill::epochs_to_within;
    let history = [10.0, 5.0, 2.0, 1.04, 0.97, 1.0];
    // 5 %: the window at index 2 (2.0) is the last one outside, so windows 3.. (epoch 40) on.
    assert_eq!(epochs_to_within(&history, 0.05), Some(40));
    // 1 %: 0.97 at index 4 is outside; only the final window is inside.
    assert_eq!(epochs_to_within(&history, 0.01), Some(60));
    // A history inside the band from the start needs its first window.
    assert_eq!(epochs_to_within(&[1.0, 1.0], 0.01), Some(10));
    // A late excursion counts: the band must hold from then on.
    assert_eq!(epochs_to_within(&[1.0, 3.0, 1.0, 1.0], 0.05), Some(30));
    assert_eq!(epochs_to_within(&[], 0.05), None);
    assert_eq!(epochs_to_within(&[1.0, 0.0], 0.05), None);
    assert_eq!(epochs_to_within(&[1.0, f64::NAN], 0.05), None);
    // A non-finite window before the end is outside the band.
    assert_eq!(epochs_to_within(&[f64::NAN, 1.0], 0.05), Some(20));
}

#[test]
fn the_summary_states_the_audit_and_epoch_figures_from_the_reports() {
    let text = r#"{"shape":"X","cache_hit":false,"train_seconds":1.0,"epochs":40,"final_loss":1.0,"final_components":[1.0,0.0,0.0],"loss_every_10_epochs":[4.0,2.0,1.02,1.0],"extent":{"lo":[0.0,0.0],"hi":[1.0,1.0],"size":1.0},"reproductions":[],"mean_dtw_rel":0.01,"max_end_rel":0.001,"demo_spread":0.02,"reproduces_within_spread":true,"audit":{"grid_per_axis":8,"grid_max":-0.1,"grid_mean":-0.2,"grid_fraction_non_negative":0.0,"rollout_max":-0.1,"rollout_fraction_non_negative":0.0,"pair_rate_min":1.0,"pair_rate_mean":1.0,"pair_max_growth":1.0,"claimed_rate":0.5},"velocity_eval_us":10.0}"#;
    let a: reports::skill::SkillReport = serde_json::from_str(text).unwrap();
    let mut b = a.clone();
    b.shape = "Y".into();
    b.audit.grid_fraction_non_negative = 0.5;
    b.reproduces_within_spread = false;
    b.loss_every_10_epochs = vec![9.0, 1.0, 1.0, 1.0];
    let mut c = b.clone();
    c.shape = "Z".into();
    c.audit.grid_fraction_non_negative = 0.9;
    let md = reports::skill::summary_markdown(&[a, b, c]);
    assert!(md.contains("1 of 3 shapes reproduce"), "{md}");
    assert!(md.contains("is 0.0–90.0 % (median 50.0 %)"), "{md}");
    assert!(md.contains("whole grid: X."), "{md}");
    // X needs 30 epochs for 5 % (1.02 is inside), Y and Z 20.
    assert!(
        md.contains("within 5 % of its final value after 20–30 epochs (median 20; 3 shapes)"),
        "{md}"
    );
    assert!(
        md.contains("within 1 % of its final value after 20–40 epochs (median 20; 3 shapes)"),
        "{md}"
    );
}
