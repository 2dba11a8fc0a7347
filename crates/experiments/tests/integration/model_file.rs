//! NCDS model files: exact round trip and every bad-file case.

use std::collections::BTreeMap;

use experiments::model_file::{ModelFileError, load, save};
use fields::VectorField;
use ncds::{Ncds, NcdsWeights, Normalisation};

fn weights() -> NcdsWeights {
    let norm = Normalisation {
        goal: vec![0.5, -1.0],
        scale: 42.0,
        time_scale: 0.0057,
    };
    NcdsWeights::initial(2, &[12, 7], 6, 2e-3, norm, 9).unwrap()
}

fn saved() -> (tempfile::TempDir, NcdsWeights) {
    let dir = tempfile::tempdir().unwrap();
    let w = weights();
    let mut prov = BTreeMap::new();
    prov.insert("cache_key".to_string(), "abc".to_string());
    save(dir.path(), &w, prov).unwrap();
    (dir, w)
}

#[test]
fn round_trip_is_exact() {
    let (dir, w) = saved();
    let (back, meta) = load(dir.path()).unwrap();
    assert_eq!(back, w);
    assert_eq!(meta.provenance["cache_key"], "abc");
    assert_eq!(meta.hidden, vec![12, 7]);
    let x = nalgebra::Vector2::new(3.0, 4.0);
    let (a, b) = (Ncds::<2>::new(&w).unwrap(), Ncds::<2>::new(&back).unwrap());
    assert_eq!(a.velocity(&x).unwrap(), b.velocity(&x).unwrap());
}

fn edit_json(dir: &std::path::Path, f: impl Fn(&mut serde_json::Value)) {
    let p = dir.join("model.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
}

fn message(dir: &std::path::Path) -> String {
    let e = load(dir).unwrap_err();
    assert!(matches!(
        e,
        ModelFileError::Invalid { .. } | ModelFileError::Io { .. }
    ));
    e.to_string()
}

#[test]
fn bad_files_give_clear_errors() {
    let (dir, _) = saved();
    edit_json(dir.path(), |v| v["version"] = 2.into());
    assert!(message(dir.path()).contains("version 2 is not supported"));

    let (dir, _) = saved();
    edit_json(dir.path(), |v| v["format"] = "something-else".into());
    assert!(message(dir.path()).contains("format"));

    let (dir, _) = saved();
    edit_json(dir.path(), |v| v["hidden"] = serde_json::json!([12, 8]));
    let m = message(dir.path());
    assert!(m.contains("layer1.weight") && m.contains("shape"), "{m}");

    let (dir, _) = saved();
    edit_json(dir.path(), |v| v["hidden"] = serde_json::json!([12]));
    let m = message(dir.path());
    assert!(m.contains("shape") || m.contains("tensors"), "{m}");

    let (dir, _) = saved();
    edit_json(dir.path(), |v| v["hidden"] = serde_json::json!([12, 7, 5]));
    assert!(message(dir.path()).contains("layer2.weight"));

    // A file without the ε tensor.
    let (dir, _) = saved();
    let st = dir.path().join("model.safetensors");
    let bytes = std::fs::read(&st).unwrap();
    let file = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let kept: Vec<(String, safetensors::tensor::TensorView)> = file
        .tensors()
        .into_iter()
        .filter(|(n, _)| n != "eps_raw")
        .collect();
    std::fs::write(&st, safetensors::serialize(kept, None).unwrap()).unwrap();
    assert!(message(dir.path()).contains("missing tensor `eps_raw`"));

    let (dir, _) = saved();
    edit_json(dir.path(), |v| v["scale"] = (-1.0).into());
    assert!(message(dir.path()).contains("scale"));

    let (dir, _) = saved();
    std::fs::write(dir.path().join("model.json"), "{ not json").unwrap();
    assert!(message(dir.path()).contains("not a model description"));

    let (dir, _) = saved();
    let st = dir.path().join("model.safetensors");
    let bytes = std::fs::read(&st).unwrap();
    std::fs::write(&st, &bytes[..bytes.len() / 2]).unwrap();
    assert!(message(dir.path()).contains("not a safetensors file"));

    let (dir, _) = saved();
    std::fs::remove_file(dir.path().join("model.safetensors")).unwrap();
    assert!(message(dir.path()).contains("model.safetensors"));

    let empty = tempfile::tempdir().unwrap();
    assert!(message(empty.path()).contains("model.json"));
}
