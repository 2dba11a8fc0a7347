//! The CDF's data through the cache and their file: made once, then loaded the same; a
//! damaged entry is made again; files of another robot or other settings are refused; the
//! measurement on held-back pairs runs and reports finite numbers.

use cdf::{Cdf, CdfConfig};
use kinematics_panda::{Panda, RobotHulls, RobotMeshes};

fn tiny() -> CdfConfig {
    CdfConfig {
        r: [0.45, 0.55],
        z: [0.35, 0.45],
        spacing: 0.05,
        starts: 3,
        ..CdfConfig::default()
    }
}

#[test]
fn the_data_are_made_once_then_loaded_the_same_and_a_damaged_entry_is_made_again() {
    let panda = Panda::new();
    let hulls = RobotHulls::new(&RobotMeshes::new(&panda).unwrap()).unwrap();
    let cache = tempfile::tempdir().unwrap();
    let (made, fit) =
        experiments::cdf::fit_or_load(&panda, &hulls, &tiny(), cache.path(), |_, _| {}).unwrap();
    assert!(!fit.cached && fit.total > 0 && fit.nodes == 9);
    let (loaded, again) =
        experiments::cdf::fit_or_load(&panda, &hulls, &tiny(), cache.path(), |_, _| {}).unwrap();
    assert!(again.cached);
    assert_eq!(made, loaded);
    assert_eq!(fit.stored, again.stored);
    // Damage the tensors: the entry claims the key but does not load, so it is made again.
    let entry = cache.path().join("cdf").join(&fit.cache_key[..16]);
    std::fs::write(entry.join("model.safetensors"), b"not tensors").unwrap();
    let (remade, third) =
        experiments::cdf::fit_or_load(&panda, &hulls, &tiny(), cache.path(), |_, _| {}).unwrap();
    assert!(!third.cached);
    assert_eq!(remade, made);
    // Saved elsewhere and read back with other settings or another finger opening: refused.
    let out = tempfile::tempdir().unwrap();
    experiments::cdf::save(out.path(), &panda, &made, &fit.cache_key).unwrap();
    let (back, key) = experiments::cdf::load(out.path(), &panda, &hulls, &tiny()).unwrap();
    assert_eq!((back, key), (made.clone(), fit.cache_key.clone()));
    let other = CdfConfig { seed: 99, ..tiny() };
    assert!(experiments::cdf::load(out.path(), &panda, &hulls, &other).is_err());
    let mut held = hulls.clone();
    held.hold(kinematics_panda::Held {
        name: "plate".into(),
        link: panda.link("panda_hand").unwrap(),
        link_from_object: kinematics_panda::Pose::identity(),
        shape: parry3d_f64::shape::SharedShape::ball(0.05),
    })
    .unwrap();
    assert!(experiments::cdf::load(out.path(), &panda, &held, &tiny()).is_err());
}

#[test]
fn the_measurement_reports_finite_errors_on_held_back_pairs() {
    let panda = Panda::new();
    let hulls = RobotHulls::new(&RobotMeshes::new(&panda).unwrap()).unwrap();
    let data = cdf::CdfData::generate(&panda, &hulls, &tiny(), |_, _| {}).unwrap();
    let field = Cdf::new(data).unwrap();
    let held = experiments::cdf::held_back(&panda, &hulls, 12, 4);
    let q = experiments::cdf::measure(&field, &panda, &hulls, &held, 12);
    assert_eq!(q.pairs, 12);
    assert_eq!(q.with_reference, held.len());
    // The exact-by-construction field is unsigned: the cloud signs it.
    assert_eq!(q.sign_agrees, None);
    assert!(q.with_reference > 0);
    // The tiny grid (r 0.45–0.55 m, z 0.35–0.45 m) covers few of the pairs' points: some
    // are unknown to it, and every known pair is counted near or far.
    assert!(q.unknown > 0, "{q:?}");
    assert_eq!(q.near.count + q.far.count, q.with_reference - q.unknown);
    for v in [q.near.mae, q.far.mae, q.eikonal.0, q.lands_within_1cm] {
        assert!(v.is_finite());
    }
    // Same seed, same numbers.
    let held_again = experiments::cdf::held_back(&panda, &hulls, 12, 4);
    assert_eq!(held, held_again);
    let again = experiments::cdf::measure(&field, &panda, &hulls, &held_again, 12);
    assert_eq!(
        (q.near, q.far, q.unknown),
        (again.near, again.far, again.unknown)
    );
}
