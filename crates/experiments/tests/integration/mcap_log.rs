//! Rollout logs: round trip, the contract seen through the raw `mcap` reader, and bad files.

use std::collections::BTreeMap;

use formats::mcap_log::{
    self, BASE_TOPIC, LogStep, LoggedRollout, MODULATED_TOPIC, Outline, ROLLOUT_GAP_S, RolloutLog,
    SCENE_TOPIC, SCHEMA_NAME, TF_TOPIC,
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
    let outlines = vec![Outline {
        name: "obstacle/0".into(),
        points: (0..12)
            .map(|k| {
                let a = k as f64 / 12.0 * std::f64::consts::TAU;
                [0.5 + 0.2 * a.cos(), -0.3 + 0.2 * a.sin()]
            })
            .collect(),
    }];
    RolloutLog {
        scenario,
        rollouts,
        outlines,
    }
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
    let steps: usize = log
        .rollouts
        .iter()
        .map(|r| r.base.len() + r.modulated.len())
        .sum();
    // Every step once on its topic and once as a transform; the outlines and each rollout's
    // paths as scene updates.
    let expected = 2 * steps + 1 + log.rollouts.len();
    assert_eq!(stats.message_count as usize, expected);
    assert!(!summary.chunk_indexes.is_empty());
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd")
    );
    // Where the documented timeline puts each rollout: after the previous one's last step
    // and a gap of ROLLOUT_GAP_S.
    let mut starts = vec![0.0];
    for r in &log.rollouts {
        let end = r
            .base
            .iter()
            .chain(&r.modulated)
            .map(|s| s.t)
            .fold(0.0, f64::max);
        starts.push(starts.last().unwrap() + end + ROLLOUT_GAP_S);
    }
    let ns = |s: f64| (s * 1e9).round() as u64;
    let mut per_topic: BTreeMap<String, usize> = BTreeMap::new();
    let mut outline_points = Vec::new();
    let mut moving: BTreeMap<String, Vec<(u64, f64, f64)>> = BTreeMap::new();
    let mut last_time = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "json");
        assert!(m.log_time >= last_time, "messages are in time order");
        last_time = m.log_time;
        let schema = m.channel.schema.as_ref().unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        *per_topic.entry(m.channel.topic.clone()).or_default() += 1;
        let topic = m.channel.topic.as_str();
        if topic == SCENE_TOPIC {
            assert_eq!(
                (schema.name.as_str(), schema.encoding.as_str()),
                ("foxglove.SceneUpdate", "jsonschema")
            );
            for e in v["entities"].as_array().unwrap() {
                assert_eq!(e["frame_id"], "world");
                let id = e["id"].as_str().unwrap();
                let line = &e["lines"][0];
                let stamp = e["timestamp"]["sec"].as_u64().unwrap() * 1_000_000_000
                    + e["timestamp"]["nsec"].as_u64().unwrap();
                assert_eq!(stamp, m.log_time);
                if let Some(rest) = id.strip_prefix("rollout/") {
                    let (r, which) = rest.split_once('/').unwrap();
                    let r: usize = r.parse().unwrap();
                    assert_eq!(m.log_time, ns(starts[r]));
                    assert_eq!(line["type"], 0, "a path is a line strip");
                    let steps = if which == "base" {
                        &log.rollouts[r].base
                    } else {
                        &log.rollouts[r].modulated
                    };
                    let pts = line["points"].as_array().unwrap();
                    assert_eq!(pts.len(), steps.len());
                    assert_eq!(pts[3]["x"].as_f64().unwrap(), steps[3].q[0]);
                } else {
                    assert_eq!(line["type"], 1, "an outline is a line loop");
                    for p in line["points"].as_array().unwrap() {
                        outline_points.push([p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap()]);
                    }
                }
            }
            continue;
        }
        if topic == TF_TOPIC {
            assert_eq!(schema.name, "foxglove.FrameTransforms");
            let tf = &v["transforms"][0];
            assert_eq!(tf["parent_frame_id"], "world");
            assert_eq!(tf["rotation"]["w"], 1.0);
            moving
                .entry(tf["child_frame_id"].as_str().unwrap().to_string())
                .or_default()
                .push((
                    m.log_time,
                    tf["translation"]["x"].as_f64().unwrap(),
                    tf["translation"]["y"].as_f64().unwrap(),
                ));
            continue;
        }
        assert_eq!(
            (schema.name.as_str(), schema.encoding.as_str()),
            (SCHEMA_NAME, "jsonschema")
        );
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
        let r = v["rollout"].as_u64().unwrap() as usize;
        // The rollout's own time in the message, the joined timeline in the record.
        assert_eq!(m.log_time, ns(starts[r] + v["t"].as_f64().unwrap()));
        if topic == BASE_TOPIC {
            assert_eq!(v["fc"], v["fm"]);
        }
    }
    assert_eq!(per_topic[BASE_TOPIC], 40 + 41 + 42);
    assert_eq!(per_topic[MODULATED_TOPIC], 55 + 54 + 53);
    assert_eq!(per_topic[TF_TOPIC], steps);
    assert_eq!(per_topic[SCENE_TOPIC], 1 + log.rollouts.len());
    assert_eq!(outline_points, log.outlines[0].points);
    // The moving frames follow the states, rollout after rollout without overlapping.
    let modulated: Vec<&LogStep> = log.rollouts.iter().flat_map(|r| &r.modulated).collect();
    let frames = &moving["modulated"];
    assert_eq!(frames.len(), modulated.len());
    for (f, s) in frames.iter().zip(&modulated) {
        assert_eq!((f.1, f.2), (s.q[0], s.q[1]));
    }
    assert!(frames.windows(2).all(|w| w[0].0 < w[1].0));
    assert_eq!(moving["base"].len(), 40 + 41 + 42);
    // Foxglove's schemas are valid JSON with the fields used.
    for (text, title) in [
        (mcap_log::SCENE_UPDATE_SCHEMA, "foxglove.SceneUpdate"),
        (
            mcap_log::FRAME_TRANSFORMS_SCHEMA,
            "foxglove.FrameTransforms",
        ),
    ] {
        let schema: serde_json::Value = serde_json::from_str(text).unwrap();
        assert_eq!(schema["title"], title);
    }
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
    assert_eq!(meta["log_format_version"], "2");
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
    let mut log = sample_log();
    log.outlines[0].points[4][1] = f64::INFINITY;
    let err = mcap_log::encode(&log).unwrap_err();
    assert!(format!("{err:#}").contains("obstacle/0"), "{err:#}");
}

#[test]
fn another_format_version_is_refused() {
    let mut w = mcap::Writer::new(std::io::Cursor::new(Vec::new())).unwrap();
    let mut meta = BTreeMap::new();
    meta.insert("log_format_version".to_string(), "3".to_string());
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
