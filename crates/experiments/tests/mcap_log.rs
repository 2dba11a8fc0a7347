//! Rollout logs: round trip, the contract seen through the raw `mcap` reader, and bad files.

use std::collections::BTreeMap;

use formats::mcap_log::{
    self, BASE_TOPIC, LogStep, LoggedRollout, MODULATED_TOPIC, RolloutLog, SCHEMA_NAME,
};

fn step(rollout: usize, k: usize, modulated: bool) -> LogStep {
    let t = 0.01 * k as f64;
    let q = vec![t.sin() + rollout as f64, -t];
    let fc = vec![t.cos(), -1.0];
    let fm = if modulated {
        vec![0.5 * t.cos(), -1.0 + 0.1 * t]
    } else {
        fc.clone()
    };
    LogStep {
        rollout,
        t,
        q,
        fc,
        fm,
        gamma: Some(0.3 - t),
        gamma_true: if k == 0 { None } else { Some(0.31 - t) },
        flags: if k % 7 == 3 {
            vec!["inside_barrier".into(), "ill_conditioned".into()]
        } else {
            vec![]
        },
    }
}

fn sample_log() -> RolloutLog {
    let mut scenario = BTreeMap::new();
    scenario.insert("shape".into(), "Sine".into());
    scenario.insert(
        "obstacle".into(),
        r#"{"kind":"circle","at":[-20.0,5.0]}"#.into(),
    );
    let rollouts = (0..3)
        .map(|r| LoggedRollout {
            base: (0..40 + r).map(|k| step(r, k, false)).collect(),
            modulated: (0..55 - r).map(|k| step(r, k, true)).collect(),
        })
        .collect();
    RolloutLog { scenario, rollouts }
}

#[test]
fn logs_round_trip_through_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run/rollouts.mcap");
    let log = sample_log();
    experiments::files::write_log(&path, &log).unwrap();
    let back = experiments::files::read_log(&path).unwrap();
    // Bit-exact floats (serde_json's float_roundtrip parser).
    assert!(
        back == log,
        "the log read back differs from the one written"
    );
    // Nothing but the file in the directory (atomic write).
    assert_eq!(
        std::fs::read_dir(path.parent().unwrap()).unwrap().count(),
        1
    );
}

#[test]
fn a_third_party_reader_sees_the_documented_contract() {
    let log = sample_log();
    let bytes = mcap_log::encode(&log).unwrap();
    // Raw mcap crate, no sdt code: topics, encodings, schema, message counts, JSON fields.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let stats = summary.stats.as_ref().unwrap();
    let expected: usize = log
        .rollouts
        .iter()
        .map(|r| r.base.len() + r.modulated.len())
        .sum();
    assert_eq!(stats.message_count as usize, expected);
    assert!(!summary.chunk_indexes.is_empty());
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd")
    );
    let mut per_topic: BTreeMap<String, usize> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "json");
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(
            (schema.name.as_str(), schema.encoding.as_str()),
            (SCHEMA_NAME, "jsonschema")
        );
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        for key in [
            "rollout",
            "t",
            "q",
            "fc",
            "fm",
            "gamma",
            "gamma_true",
            "flags",
        ] {
            assert!(v.get(key).is_some(), "missing {key}");
        }
        assert_eq!(m.log_time, (v["t"].as_f64().unwrap() * 1e9).round() as u64);
        if m.channel.topic == BASE_TOPIC {
            assert_eq!(v["fc"], v["fm"]);
        }
        *per_topic.entry(m.channel.topic.clone()).or_default() += 1;
    }
    assert_eq!(per_topic[BASE_TOPIC], 40 + 41 + 42);
    assert_eq!(per_topic[MODULATED_TOPIC], 55 + 54 + 53);
    // The schema itself is valid JSON naming every required field.
    let schema: serde_json::Value = serde_json::from_str(mcap_log::STEP_SCHEMA).unwrap();
    assert_eq!(schema["required"].as_array().unwrap().len(), 8);
    // Scenario metadata with the format version.
    let idx = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "scenario")
        .unwrap();
    let meta = mcap::read::metadata(&bytes, idx).unwrap().metadata;
    assert_eq!(meta["shape"], "Sine");
    assert_eq!(meta["log_format_version"], "1");
}

#[test]
fn bad_logs_and_bad_steps_are_clear_errors() {
    let err = mcap_log::decode(b"not an mcap file").unwrap_err();
    assert!(format!("{err:#}").contains("MCAP"), "{err:#}");
    // A truncated file.
    let bytes = mcap_log::encode(&sample_log()).unwrap();
    assert!(mcap_log::decode(&bytes[..bytes.len() / 2]).is_err());
    // A valid MCAP file without the scenario record.
    let mut w = mcap::Writer::new(std::io::Cursor::new(Vec::new())).unwrap();
    w.finish().unwrap();
    let empty = w.into_inner().into_inner();
    let err = mcap_log::decode(&empty).unwrap_err();
    assert!(format!("{err:#}").contains("scenario"), "{err:#}");
    // Non-finite values and mismatched lengths are refused when writing.
    let mut log = sample_log();
    log.rollouts[1].modulated[5].q[0] = f64::NAN;
    let err = mcap_log::encode(&log).unwrap_err();
    assert!(format!("{err:#}").contains("rollout 1"), "{err:#}");
    let mut log = sample_log();
    log.rollouts[0].base[2].fc.pop();
    assert!(mcap_log::encode(&log).is_err());
    let mut log = sample_log();
    log.rollouts[2].base[0].rollout = 0;
    assert!(mcap_log::encode(&log).is_err());
}

#[test]
fn another_format_version_is_refused() {
    let mut w = mcap::Writer::new(std::io::Cursor::new(Vec::new())).unwrap();
    let mut meta = BTreeMap::new();
    meta.insert("log_format_version".to_string(), "2".to_string());
    w.write_metadata(&mcap::records::Metadata {
        name: "scenario".into(),
        metadata: meta,
    })
    .unwrap();
    w.finish().unwrap();
    let bytes = w.into_inner().into_inner();
    let err = mcap_log::decode(&bytes).unwrap_err();
    assert!(format!("{err:#}").contains("version"), "{err:#}");
}
