//! Structure-aware fuzzing of the parsers a user feeds: trajectory CSVs, point CSVs, the
//! `panda-query` JSON, model files and MCAP logs. Each generator builds inputs near the valid
//! form (the right header, a wrong one; numbers, huge numbers, `nan`, `inf`, garbage, missing
//! and extra fields; flipped bytes of a valid file) and checks the contract: no panic, and
//! either a typed error that names where, or a value with only finite numbers.
//!
//! Cases per property: `FUZZ_CASES` (CI's budget); set `PROPTEST_CASES` for a longer run.

use std::collections::BTreeMap;

use kinematics_panda::Panda;
use proptest::prelude::*;

const FUZZ_CASES: u32 = 1500;

fn config() -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(FUZZ_CASES);
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// One CSV field: mostly numbers of every size, sometimes the things users write by mistake.
fn field() -> impl Strategy<Value = String> {
    prop_oneof![
        6 => any::<f64>().prop_map(|v| format!("{v}")),
        3 => (-1e3f64..1e3).prop_map(|v| format!("{v}")),
        1 => Just("nan".to_string()),
        1 => Just("inf".to_string()),
        1 => Just("-inf".to_string()),
        1 => Just("1e400".to_string()),
        1 => Just(String::new()),
        1 => Just("\"1,5\"".to_string()),
        1 => "[ -~]{0,6}",
    ]
}

/// A header drawn from the valid ones, their near misses, and noise.
fn header(valid: &'static [&'static str]) -> impl Strategy<Value = String> {
    prop_oneof![
        4 => proptest::sample::select(valid).prop_map(str::to_string),
        1 => Just("x0".to_string()),
        1 => Just("t,x0,x1,x1".to_string()),
        1 => Just("x0, x1".to_string()),
        1 => Just(String::new()),
        1 => "[a-z0-9,]{0,12}",
    ]
}

/// A CSV: a header, then rows of 0–5 fields, separated by `\n` or `\r\n`, sometimes with a
/// trailing separator.
fn csv(valid: &'static [&'static str]) -> impl Strategy<Value = String> {
    (
        header(valid),
        proptest::collection::vec(proptest::collection::vec(field(), 0..5), 0..8),
        any::<bool>(),
        any::<bool>(),
    )
        .prop_map(|(h, rows, crlf, trailing)| {
            let sep = if crlf { "\r\n" } else { "\n" };
            let mut text = h;
            for r in rows {
                text.push_str(sep);
                text.push_str(&r.join(","));
            }
            if trailing {
                text.push_str(sep);
            }
            text
        })
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn point_csvs_give_finite_points_or_an_error_naming_the_file(text in csv(&["x0,x1", "x0,x1,x2"])) {
        match formats::points_csv::parse(&text, "fuzz.csv") {
            Ok((dim, flat)) => {
                prop_assert!(dim == 2 || dim == 3);
                prop_assert!(!flat.is_empty() && flat.len() % dim == 0);
                prop_assert!(flat.iter().all(|v| v.is_finite()));
            }
            Err(e) => {
                prop_assert!(e.to_string().starts_with("fuzz.csv: line "), "{e}");
            }
        }
    }

    #[test]
    fn trajectory_csvs_give_finite_trajectories_or_an_error_naming_the_file(
        text in csv(&["t,x0,x1", "t,x0,x1,fc0,fc1,fm0,fm1,gamma", "t,x0,x1,x2"])
    ) {
        match formats::trajectory_csv::parse(&text, "fuzz.csv") {
            Ok(f) => {
                let t = &f.trajectory;
                prop_assert!(t.times().iter().all(|v| v.is_finite()));
                prop_assert!(t.states().as_flat().iter().all(|v| v.is_finite()));
                prop_assert!(t.times().windows(2).all(|w| w[1] > w[0]));
                if let Some(g) = &f.gamma {
                    prop_assert!(g.iter().all(|v| v.is_finite()));
                }
            }
            Err(e) => {
                prop_assert!(e.to_string().starts_with("fuzz.csv: line "), "{e}");
            }
        }
    }
}

/// A JSON number, or a value of the wrong kind.
fn json_value() -> impl Strategy<Value = serde_json::Value> {
    prop_oneof![
        6 => (-4.0f64..4.0).prop_map(|v| serde_json::json!(v)),
        2 => any::<f64>()
            .prop_filter("JSON numbers are finite", |v| v.is_finite())
            .prop_map(|v| serde_json::json!(v)),
        1 => Just(serde_json::json!("1.0")),
        1 => Just(serde_json::json!(null)),
        1 => Just(serde_json::json!([1.0])),
    ]
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn panda_queries_parse_to_valid_configurations_and_points_or_an_error(
        configs in proptest::collection::vec(proptest::collection::vec(json_value(), 5..9), 0..3),
        points in proptest::collection::vec(proptest::collection::vec(json_value(), 2..5), 0..4),
        drop_configs in proptest::bool::weighted(0.1),
    ) {
        let panda = Panda::new();
        let mut doc = serde_json::json!({ "configs": configs, "points": points });
        if drop_configs {
            doc.as_object_mut().unwrap().remove("configs");
        }
        match experiments::panda::parse_query(&panda, &doc.to_string()) {
            Ok(q) => {
                for c in &q.configs {
                    prop_assert!(c.iter().all(|v| v.is_finite()));
                    prop_assert!(panda.config(c.as_slice()).is_ok());
                }
                for p in &q.points {
                    prop_assert!(p.coords.norm() <= kinematics_panda::QUERY_RANGE);
                }
            }
            Err(e) => {
                let m = format!("{e:#}");
                prop_assert!(m.contains("configs") || m.contains("points"), "{m}");
            }
        }
    }
}

/// A valid Bernstein model directory's two files.
fn model_files() -> (Vec<u8>, Vec<u8>) {
    let dir = tempfile::tempdir().unwrap();
    let w = (0..16).map(|i| (i as f64 * 0.3).cos()).collect();
    let f = sdf_bp::BernsteinSdf::new(
        4,
        nalgebra::Vector2::new(-1.0, -1.0),
        nalgebra::Vector2::new(1.0, 1.0),
        w,
    )
    .unwrap();
    experiments::sdf_file::save_bernstein(dir.path(), &f, None, BTreeMap::new()).unwrap();
    (
        std::fs::read(dir.path().join("model.json")).unwrap(),
        std::fs::read(dir.path().join("model.safetensors")).unwrap(),
    )
}

/// A valid rollout log.
fn log_bytes() -> Vec<u8> {
    let step = |t: f64| formats::mcap_log::LogStep {
        rollout: 0,
        t,
        q: vec![t, -t],
        fc: vec![1.0, 0.0],
        fm: vec![1.0, 0.1],
        gamma: Some(0.5),
        gamma_true: Some(0.5),
        flags: Vec::new(),
    };
    let log = formats::mcap_log::RolloutLog {
        scenario: BTreeMap::from([("shape".to_string(), "Sine".to_string())]),
        rollouts: vec![formats::mcap_log::LoggedRollout {
            base: vec![step(0.0), step(0.1)],
            modulated: vec![step(0.0), step(0.1)],
        }],
        outlines: vec![formats::mcap_log::Outline {
            name: "obstacle/0".into(),
            points: vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
        }],
    };
    formats::mcap_log::encode(&log).unwrap()
}

/// `bytes` with up to eight bytes changed and possibly cut short.
fn mutated(bytes: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let n = bytes.len();
    (
        proptest::collection::vec((0..n, any::<u8>()), 0..8),
        proptest::option::weighted(0.2, 0..n),
    )
        .prop_map(move |(flips, cut)| {
            let mut b = bytes.clone();
            for (i, v) in flips {
                b[i] = v;
            }
            if let Some(c) = cut {
                b.truncate(c);
            }
            b
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: config().cases / 3, ..config() })]

    #[test]
    fn damaged_model_files_load_to_finite_fields_or_an_error(
        json in mutated(model_files().0),
        tensors in mutated(model_files().1),
        which in 0u8..3,
    ) {
        let (good_json, good_tensors) = model_files();
        let dir = tempfile::tempdir().unwrap();
        let (j, t) = match which {
            0 => (json, good_tensors),
            1 => (good_json, tensors),
            _ => (json, tensors),
        };
        std::fs::write(dir.path().join("model.json"), j).unwrap();
        std::fs::write(dir.path().join("model.safetensors"), t).unwrap();
        if let Ok((experiments::sdf_file::LoadedSdf::Bernstein2(f), _)) = experiments::sdf_file::load(dir.path()) {
            use fields::DistanceField;
            prop_assert!(f.weights().iter().all(|w| w.is_finite()));
            prop_assert!(f.distance(&nalgebra::Vector2::new(0.3, -0.2)).is_finite());
        }
    }

    #[test]
    fn damaged_logs_decode_or_give_an_error(bytes in mutated(log_bytes())) {
        if let Ok(log) = formats::mcap_log::decode(&bytes) {
            for r in &log.rollouts {
                for s in r.base.iter().chain(&r.modulated) {
                    prop_assert!(s.t.is_finite());
                }
            }
        }
    }
}

/// The finding kept as a regression case, exhaustively: every single damaged byte of a log
/// (three values per position) decodes or gives an error. A damaged length inside a zstd
/// chunk used to make the `mcap` reader reserve exabytes and abort the whole process.
#[test]
fn every_single_damaged_byte_of_a_log_decodes_or_gives_an_error() {
    let good = log_bytes();
    for i in 0..good.len() {
        for v in [0x00, 0xff, good[i] ^ 0x80] {
            let mut b = good.clone();
            b[i] = v;
            if let Ok(log) = formats::mcap_log::decode(&b) {
                assert!(
                    log.rollouts
                        .iter()
                        .flat_map(|r| r.base.iter().chain(&r.modulated))
                        .all(|s| s.t.is_finite()),
                    "byte {i} = {v}"
                );
            }
        }
    }
}
