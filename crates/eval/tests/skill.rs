//! The skill pipeline on real LASA data with a tiny model: files, report, cache, plot.

mod common;

use eval::lasa::LasaDataset;
use eval::skill::{SkillConfig, demo_spread, extent, run};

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
    // The spread of the demonstrations is the measured 2.1 % for Sine.
    assert!(
        (r.demo_spread - 0.0208).abs() < 0.001,
        "spread {}",
        r.demo_spread
    );
    let spread = demo_spread(&shape, &extent(&shape)).unwrap();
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

    let svg = dir.path().join("field.svg");
    let demos: Vec<&fields::Trajectory> = shape.demos.iter().map(|d| &d.trajectory).collect();
    eval::plot::field_svg(
        &svg,
        "Sine",
        &first.model,
        &r.extent,
        &demos,
        &first.rollouts,
    )
    .unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.contains("polyline") && text.len() > 10_000);
    let csv = eval::skill::reproductions_csv(&first.rollouts);
    assert!(csv.starts_with("demo,t,x0,x1\n1,0,"));
}
