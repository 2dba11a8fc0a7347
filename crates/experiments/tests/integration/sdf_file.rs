//! Distance-field files: exact round trip (2-D and 3-D) and every bad-file case.

use std::collections::BTreeMap;
use std::path::Path;

use experiments::model_file::ModelFileError;
use experiments::sdf_file::{LoadedSdf, load, save_bernstein};
use nalgebra::{Vector2, Vector3};
use scenario::obstacles::ObstacleKind;
use sdf_bp::BernsteinSdf;

fn field2() -> BernsteinSdf<2> {
    let w = (0..36).map(|i| (i as f64 * 0.37).sin()).collect();
    BernsteinSdf::new(6, Vector2::new(-1.0, -0.5), Vector2::new(1.0, 0.7), w).unwrap()
}

fn saved() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let prov = BTreeMap::from([("cache_key".to_string(), "k".to_string())]);
    save_bernstein(
        dir.path(),
        &field2(),
        Some(ObstacleKind::Arc.description()),
        prov,
    )
    .unwrap();
    dir
}

fn message(dir: &Path) -> String {
    match load(dir) {
        Err(e @ (ModelFileError::Invalid { .. } | ModelFileError::Io { .. })) => e.to_string(),
        Err(e) => format!("unexpected error kind: {e}"),
        Ok(_) => panic!("a bad file was accepted"),
    }
}

fn edit_json(dir: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let path = dir.join("model.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(&path, serde_json::to_string(&v).unwrap()).unwrap();
}

#[test]
fn round_trips_are_exact() {
    let dir = saved();
    let (field, meta) = load(dir.path()).unwrap();
    assert_eq!(field, LoadedSdf::Bernstein2(field2()));
    assert_eq!(meta.obstacle, Some(ObstacleKind::Arc.description()));
    assert_eq!(meta.provenance["cache_key"], "k");

    let w = (0..64).map(|i| i as f64 * 0.01).collect();
    let f3 = BernsteinSdf::new(4, Vector3::zeros(), Vector3::new(1.0, 2.0, 3.0), w).unwrap();
    let dir3 = tempfile::tempdir().unwrap();
    save_bernstein(dir3.path(), &f3, None, BTreeMap::new()).unwrap();
    assert_eq!(load(dir3.path()).unwrap().0, LoadedSdf::Bernstein3(f3));
}

#[test]
fn network_files_round_trip_and_refuse_bad_shapes() {
    use sdf_mlp::{Activation, MlpSdf, MlpWeights};
    for activation in [Activation::Relu, Activation::Softplus { beta: 20.0 }] {
        let w = MlpWeights::initial(2, &[16, 8], activation, vec![0.1, -0.2], 0.5, 4).unwrap();
        let dir = tempfile::tempdir().unwrap();
        experiments::sdf_file::save_mlp(dir.path(), &w, None, BTreeMap::new()).unwrap();
        assert_eq!(
            load(dir.path()).unwrap().0,
            LoadedSdf::Mlp2(MlpSdf::new(w).unwrap())
        );
    }
    let w = MlpWeights::initial(3, &[8], Activation::Relu, vec![0.0; 3], 1.0, 1).unwrap();
    let dir = tempfile::tempdir().unwrap();
    experiments::sdf_file::save_mlp(dir.path(), &w, None, BTreeMap::new()).unwrap();
    assert_eq!(
        load(dir.path()).unwrap().0,
        LoadedSdf::Mlp3(MlpSdf::new(w).unwrap())
    );
    edit_json(dir.path(), |v| {
        v["model"]["hidden"] = serde_json::json!([9])
    });
    assert!(message(dir.path()).contains("layer0.weight"));
    edit_json(dir.path(), |v| {
        v["model"]["hidden"] = serde_json::json!([8]);
        v["model"]["activation"] = "softplus".into();
    });
    assert!(message(dir.path()).contains("activation"));
    edit_json(dir.path(), |v| {
        v["model"]["activation"] = "relu".into();
        v["model"]["scale"] = (-1.0).into();
    });
    assert!(message(dir.path()).contains("scale"));
}

#[test]
fn bad_files_give_clear_errors() {
    let dir = saved();
    edit_json(dir.path(), |v| v["version"] = 7.into());
    assert!(message(dir.path()).contains("version 7 is not supported"));

    let dir = saved();
    edit_json(dir.path(), |v| v["format"] = "sdt-ncds".into());
    assert!(message(dir.path()).contains("expected `sdt-sdf`"));

    let dir = saved();
    edit_json(dir.path(), |v| v["model"]["n"] = 7.into());
    let m = message(dir.path());
    assert!(m.contains("weights") && m.contains("shape"), "{m}");

    let dir = saved();
    edit_json(dir.path(), |v| v["dim"] = 3.into());
    assert!(message(dir.path()).contains("3 coordinates"));

    let dir = saved();
    edit_json(dir.path(), |v| v["dim"] = 4.into());
    assert!(message(dir.path()).contains("dimension 4"));

    let dir = saved();
    edit_json(dir.path(), |v| {
        v["model"]["upper"] = serde_json::json!([-2.0, 0.7])
    });
    assert!(message(dir.path()).contains("box"));

    let dir = saved();
    edit_json(dir.path(), |v| v["model"]["kind"] = "spline".into());
    assert!(message(dir.path()).contains("not a model description"));

    let dir = saved();
    std::fs::write(dir.path().join("model.json"), "[1, 2").unwrap();
    assert!(message(dir.path()).contains("not a model description"));

    let dir = saved();
    let st = dir.path().join("model.safetensors");
    let bytes = std::fs::read(&st).unwrap();
    std::fs::write(&st, &bytes[..bytes.len() - 9]).unwrap();
    assert!(message(dir.path()).contains("not a safetensors file"));

    let dir = saved();
    let empty: Vec<(String, safetensors::tensor::TensorView)> = Vec::new();
    std::fs::write(st_path(&dir), safetensors::serialize(empty, None).unwrap()).unwrap();
    assert!(message(dir.path()).contains("missing tensor `weights`"));

    let dir = saved();
    std::fs::remove_file(dir.path().join("model.json")).unwrap();
    assert!(message(dir.path()).contains("model.json"));

    // A NaN weight is blamed on the tensor file, with the entry (it was reported as "expected
    // 36 finite weights, found 36" against model.json).
    let dir = saved();
    let mut w: Vec<f64> = (0..36).map(|i| (i as f64 * 0.37).sin()).collect();
    w[5] = f64::NAN;
    let bytes: Vec<u8> = w.iter().flat_map(|v| v.to_le_bytes()).collect();
    let view =
        safetensors::tensor::TensorView::new(safetensors::Dtype::F64, vec![6, 6], &bytes).unwrap();
    let tensors = vec![("weights".to_string(), view)];
    std::fs::write(
        st_path(&dir),
        safetensors::serialize(tensors, None).unwrap(),
    )
    .unwrap();
    let m = message(dir.path());
    assert!(
        m.contains("model.safetensors") && m.contains("tensor `weights` entry 5 is NaN"),
        "{m}"
    );
}

fn st_path(dir: &tempfile::TempDir) -> std::path::PathBuf {
    dir.path().join("model.safetensors")
}
