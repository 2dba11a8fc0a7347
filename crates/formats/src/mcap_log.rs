//! Rollout logs as MCAP files (docs/mcap.md): one JSON message per step on `/rollout/base` and
//! `/rollout/modulated`, a JSON schema for both, and the scenario as a metadata record, so any
//! MCAP reader (Foxglove, the `mcap` CLI, Python) can replay a rollout and recompute its metrics.
//! Planar logs also carry Foxglove's own messages: the scene (obstacle outlines and each
//! rollout's two paths) as `foxglove.SceneUpdate` on `/scene` and the moving states as
//! `foxglove.FrameTransforms` on `/tf`, on one timeline where the rollouts follow each other.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::Cursor;

use anyhow::{Context, Result, anyhow, bail};
use mcap::records::{MessageHeader, Metadata};
use serde::{Deserialize, Serialize};

/// Version of the log contract, stored in the `scenario` metadata as `log_format_version`.
pub const LOG_FORMAT_VERSION: u32 = 2;
/// Topic of the rollouts of the skill alone.
pub const BASE_TOPIC: &str = "/rollout/base";
/// Topic of the rollouts of the modulated (obstacle-avoiding) field.
pub const MODULATED_TOPIC: &str = "/rollout/modulated";
/// Name of the schema of both topics.
pub const SCHEMA_NAME: &str = "sdt.RolloutStep";
/// Name of the metadata record holding the scenario.
pub const SCENARIO_METADATA: &str = "scenario";
/// Topic of the scene (planar logs): obstacle outlines and the paths, `foxglove.SceneUpdate`.
pub const SCENE_TOPIC: &str = "/scene";
/// Topic of the moving states (planar logs), `foxglove.FrameTransforms`.
pub const TF_TOPIC: &str = "/tf";
/// The fixed frame every planar message is expressed in (the dataset's own coordinates).
pub const WORLD_FRAME: &str = "world";
/// Seconds of the log's timeline between the end of one rollout and the start of the next.
pub const ROLLOUT_GAP_S: f64 = 1.0;

/// The JSON schema of the `foxglove.SceneUpdate` messages this writer emits: the subset of
/// Foxglove's type it uses (entities with line primitives), with Foxglove's field names.
pub const SCENE_UPDATE_SCHEMA: &str = r##"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "foxglove.SceneUpdate",
  "description": "Entities to add to the 3D scene (sdt writes line primitives only: obstacle outlines and rollout paths, z = 0).",
  "type": "object",
  "$defs": {
    "time": {"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}, "required": ["sec", "nsec"]},
    "vector3": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}, "required": ["x", "y", "z"]},
    "quaternion": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}, "required": ["x", "y", "z", "w"]},
    "color": {"type": "object", "properties": {"r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}, "required": ["r", "g", "b", "a"]}
  },
  "properties": {
    "deletions": {"type": "array", "items": {"type": "object"}},
    "entities": {"type": "array", "items": {
      "type": "object",
      "properties": {
        "timestamp": {"$ref": "#/$defs/time"},
        "frame_id": {"type": "string"},
        "id": {"type": "string"},
        "lifetime": {"$ref": "#/$defs/time", "description": "0: until replaced or deleted."},
        "frame_locked": {"type": "boolean"},
        "metadata": {"type": "array", "items": {"type": "object", "properties": {"key": {"type": "string"}, "value": {"type": "string"}}}},
        "lines": {"type": "array", "items": {
          "type": "object",
          "properties": {
            "type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST."},
            "pose": {"type": "object", "properties": {"position": {"$ref": "#/$defs/vector3"}, "orientation": {"$ref": "#/$defs/quaternion"}}},
            "thickness": {"type": "number"},
            "scale_invariant": {"type": "boolean"},
            "points": {"type": "array", "items": {"$ref": "#/$defs/vector3"}},
            "color": {"$ref": "#/$defs/color"},
            "colors": {"type": "array", "items": {"$ref": "#/$defs/color"}},
            "indices": {"type": "array", "items": {"type": "integer"}}
          },
          "required": ["type", "pose", "thickness", "scale_invariant", "points", "color", "colors", "indices"]
        }}
      },
      "required": ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", "lines"]
    }}
  },
  "required": ["deletions", "entities"]
}"##;

/// The JSON schema of the `foxglove.FrameTransforms` messages this writer emits.
pub const FRAME_TRANSFORMS_SCHEMA: &str = r##"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "foxglove.FrameTransforms",
  "description": "Transforms of the frames `base` and `modulated` (the two rollouts' states, z = 0) in `world`.",
  "type": "object",
  "properties": {
    "transforms": {"type": "array", "items": {
      "type": "object",
      "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}, "required": ["sec", "nsec"]},
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}, "required": ["x", "y", "z"]},
        "rotation": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}, "required": ["x", "y", "z", "w"]}
      },
      "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"]
    }}
  },
  "required": ["transforms"]
}"##;

/// The JSON schema (draft 2020-12) of one step message.
pub const STEP_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "sdt.RolloutStep",
  "description": "One step of a rollout of a 2-D or N-D dynamical system (sdt, docs/mcap.md). All vectors are in the dataset's own coordinates.",
  "type": "object",
  "properties": {
    "rollout": {"type": "integer", "minimum": 0, "description": "Index of the rollout in the file (its position; the demonstration it starts from, 0-based, unless the scenario names only_demo)."},
    "t": {"type": "number", "description": "Time since the rollout's start (s)."},
    "q": {"type": "array", "items": {"type": "number"}, "description": "State."},
    "fc": {"type": "array", "items": {"type": "number"}, "description": "Base (skill) velocity at q."},
    "fm": {"type": "array", "items": {"type": "number"}, "description": "Executed velocity; equals fc on /rollout/base."},
    "gamma": {"type": ["number", "null"], "description": "Learned distance at q (null when no obstacle is modelled)."},
    "gamma_true": {"type": ["number", "null"], "description": "Ground-truth distance at q (null when no obstacle is present)."},
    "flags": {"type": "array", "items": {"type": "string"}, "description": "Controller flags of the step (docs/mcap.md)."}
  },
  "required": ["rollout", "t", "q", "fc", "fm", "gamma", "gamma_true", "flags"]
}"#;

/// One step of a rollout, as logged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogStep {
    /// Rollout index within the file.
    pub rollout: usize,
    /// Time (s).
    pub t: f64,
    /// State.
    pub q: Vec<f64>,
    /// Base velocity at `q`.
    pub fc: Vec<f64>,
    /// Executed velocity.
    pub fm: Vec<f64>,
    /// Learned distance at `q`.
    pub gamma: Option<f64>,
    /// Ground-truth distance at `q`.
    pub gamma_true: Option<f64>,
    /// Controller flags.
    pub flags: Vec<String>,
}

/// A rollout pair: the skill alone and the modulated field, from the same start.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LoggedRollout {
    /// Steps on `/rollout/base`.
    pub base: Vec<LogStep>,
    /// Steps on `/rollout/modulated`.
    pub modulated: Vec<LogStep>,
}

/// A closed outline of an obstacle, in the dataset's own coordinates (planar logs).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Outline {
    /// A name for it (`obstacle/0`, …), the entity id in the scene.
    pub name: String,
    /// Its vertices, the last joined to the first.
    pub points: Vec<[f64; 2]>,
}

/// A whole log file: the scenario and its rollouts (index = position).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RolloutLog {
    /// The scenario record (string values; numbers and arrays JSON-encoded).
    pub scenario: BTreeMap<String, String>,
    /// The rollouts.
    pub rollouts: Vec<LoggedRollout>,
    /// The obstacles' outlines, drawn in the scene of a planar log.
    pub outlines: Vec<Outline>,
}

/// Where each rollout starts on the log's timeline (s): after the previous one's last step and
/// [`ROLLOUT_GAP_S`], so that a player shows the rollouts one after another.
pub fn rollout_offsets(log: &RolloutLog) -> Vec<f64> {
    let mut offsets = Vec::with_capacity(log.rollouts.len());
    let mut next = 0.0;
    for r in &log.rollouts {
        offsets.push(next);
        let end = r
            .base
            .iter()
            .chain(&r.modulated)
            .map(|s| s.t)
            .fold(0.0, f64::max);
        next += end + ROLLOUT_GAP_S;
    }
    offsets
}

/// Colours of the scene: obstacles red, the skill's paths gray, the executed paths blue.
const OBSTACLE_RGBA: [f64; 4] = [0.85, 0.2, 0.15, 1.0];
const BASE_RGBA: [f64; 4] = [0.55, 0.55, 0.55, 1.0];
const MODULATED_RGBA: [f64; 4] = [0.1, 0.35, 0.85, 1.0];

/// A Foxglove `Time`.
fn stamp(nanos: u64) -> serde_json::Value {
    serde_json::json!({"sec": nanos / 1_000_000_000, "nsec": nanos % 1_000_000_000})
}

/// A line entity of a scene update: `points` in the plane, a loop or a strip, one colour.
fn line_entity(
    id: &str,
    at: u64,
    points: impl Iterator<Item = [f64; 2]>,
    closed: bool,
    rgba: [f64; 4],
) -> serde_json::Value {
    let points: Vec<serde_json::Value> = points
        .map(|[x, y]| serde_json::json!({"x": x, "y": y, "z": 0.0}))
        .collect();
    serde_json::json!({
        "timestamp": stamp(at),
        "frame_id": WORLD_FRAME,
        "id": id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": false,
        "metadata": [],
        "lines": [{
            "type": if closed { 1 } else { 0 },
            "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                     "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
            "thickness": 2.0,
            "scale_invariant": true,
            "points": points,
            "color": {"r": rgba[0], "g": rgba[1], "b": rgba[2], "a": rgba[3]},
            "colors": [],
            "indices": []
        }]
    })
}

fn nanos(t: f64) -> Result<u64> {
    if !(t.is_finite() && t >= 0.0) {
        bail!("step time {t} is not a finite, non-negative number of seconds");
    }
    Ok((t * 1e9).round() as u64)
}

fn check_step(s: &LogStep, rollout: usize, topic: &str) -> Result<()> {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    let ok = s.rollout == rollout
        && finite(&s.q)
        && finite(&s.fc)
        && finite(&s.fm)
        && s.q.len() == s.fc.len()
        && s.q.len() == s.fm.len()
        && s.gamma.is_none_or(f64::is_finite)
        && s.gamma_true.is_none_or(f64::is_finite);
    if !ok {
        bail!(
            "rollout {rollout} on {topic}: a step at t = {} has a wrong rollout index, mismatched lengths or a non-finite value",
            s.t
        );
    }
    Ok(())
}

/// An MCAP writer into memory.
pub(crate) type JsonWriter = mcap::Writer<Cursor<Vec<u8>>>;

/// A writer as every sdt log is written: zstd chunks, summary and indexes, no profile, the
/// library named `sdt-formats <version>`.
pub(crate) fn json_writer() -> Result<JsonWriter> {
    mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("")
        .library(concat!("sdt-formats ", env!("CARGO_PKG_VERSION")))
        .create(Cursor::new(Vec::new()))
        .context("starting the MCAP writer")
}

/// Numbers the messages of a file in the order written, each published when logged.
#[derive(Debug, Default)]
pub(crate) struct Sequenced {
    next: u32,
}

impl Sequenced {
    /// Writes one message on `channel` at `time` (ns).
    pub(crate) fn write(
        &mut self,
        writer: &mut JsonWriter,
        channel: u16,
        time: u64,
        data: &[u8],
    ) -> Result<()> {
        writer.write_to_known_channel(
            &MessageHeader {
                channel_id: channel,
                sequence: self.next,
                log_time: time,
                publish_time: time,
            },
            data,
        )?;
        self.next = self.next.wrapping_add(1);
        Ok(())
    }
}

/// Encodes a log as MCAP bytes (zstd-compressed chunks, indexed, with the schema and metadata).
pub fn encode(log: &RolloutLog) -> Result<Vec<u8>> {
    let mut writer = json_writer()?;
    let schema = writer.add_schema(SCHEMA_NAME, "jsonschema", STEP_SCHEMA.as_bytes())?;
    let none = BTreeMap::new();
    let base = writer.add_channel(schema, BASE_TOPIC, "json", &none)?;
    let modulated = writer.add_channel(schema, MODULATED_TOPIC, "json", &none)?;
    let mut scenario = log.scenario.clone();
    scenario.insert("log_format_version".into(), LOG_FORMAT_VERSION.to_string());
    writer.write_metadata(&Metadata {
        name: SCENARIO_METADATA.into(),
        metadata: scenario,
    })?;
    // Planar logs get Foxglove's scene and transforms as well.
    let planar = log
        .rollouts
        .iter()
        .flat_map(|r| r.base.iter().chain(&r.modulated))
        .all(|s| s.q.len() == 2)
        && (!log.outlines.is_empty() || log.rollouts.iter().any(|r| !r.modulated.is_empty()));
    let foxglove = if planar {
        let scene_schema = writer.add_schema(
            "foxglove.SceneUpdate",
            "jsonschema",
            SCENE_UPDATE_SCHEMA.as_bytes(),
        )?;
        let tf_schema = writer.add_schema(
            "foxglove.FrameTransforms",
            "jsonschema",
            FRAME_TRANSFORMS_SCHEMA.as_bytes(),
        )?;
        Some((
            writer.add_channel(scene_schema, SCENE_TOPIC, "json", &none)?,
            writer.add_channel(tf_schema, TF_TOPIC, "json", &none)?,
        ))
    } else {
        None
    };
    let mut sequenced = Sequenced::default();
    let mut write = |writer: &mut JsonWriter, channel: u16, time: u64, data: &[u8]| {
        sequenced.write(writer, channel, time, data)
    };
    if let Some(o) = log
        .outlines
        .iter()
        .find(|o| o.points.iter().flatten().any(|v| !v.is_finite()))
    {
        bail!("outline {} has a non-finite point", o.name);
    }
    if let Some((scene, _)) = foxglove
        && !log.outlines.is_empty()
    {
        let entities: Vec<serde_json::Value> = log
            .outlines
            .iter()
            .map(|o| line_entity(&o.name, 0, o.points.iter().copied(), true, OBSTACLE_RGBA))
            .collect();
        let update = serde_json::json!({"deletions": [], "entities": entities});
        write(&mut writer, scene, 0, &serde_json::to_vec(&update)?)?;
    }
    let offsets = rollout_offsets(log);
    for (r, rollout) in log.rollouts.iter().enumerate() {
        let offset = offsets[r];
        let start = nanos(offset)?;
        if let Some((scene, _)) = foxglove {
            let path =
                |steps: &[LogStep]| steps.iter().map(|s| [s.q[0], s.q[1]]).collect::<Vec<_>>();
            let entities = [
                line_entity(
                    &format!("rollout/{r}/base"),
                    start,
                    path(&rollout.base).into_iter(),
                    false,
                    BASE_RGBA,
                ),
                line_entity(
                    &format!("rollout/{r}/modulated"),
                    start,
                    path(&rollout.modulated).into_iter(),
                    false,
                    MODULATED_RGBA,
                ),
            ];
            let update = serde_json::json!({"deletions": [], "entities": entities});
            write(&mut writer, scene, start, &serde_json::to_vec(&update)?)?;
        }
        // Merge the two topics by time so a player sees them side by side.
        let (mut i, mut j) = (0, 0);
        while i < rollout.base.len() || j < rollout.modulated.len() {
            let take_base = j >= rollout.modulated.len()
                || (i < rollout.base.len() && rollout.base[i].t <= rollout.modulated[j].t);
            let (step, channel, topic, frame) = if take_base {
                i += 1;
                (&rollout.base[i - 1], base, BASE_TOPIC, "base")
            } else {
                j += 1;
                (
                    &rollout.modulated[j - 1],
                    modulated,
                    MODULATED_TOPIC,
                    "modulated",
                )
            };
            check_step(step, r, topic)?;
            let t = nanos(offset + step.t)?;
            write(&mut writer, channel, t, &serde_json::to_vec(step)?)?;
            if let Some((_, tf)) = foxglove {
                let transforms = serde_json::json!({"transforms": [{
                    "timestamp": stamp(t),
                    "parent_frame_id": WORLD_FRAME,
                    "child_frame_id": frame,
                    "translation": {"x": step.q[0], "y": step.q[1], "z": 0.0},
                    "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
                }]});
                write(&mut writer, tf, t, &serde_json::to_vec(&transforms)?)?;
            }
        }
    }
    writer.finish().context("finishing the MCAP file")?;
    Ok(writer.into_inner().into_inner())
}

/// A record or a decompressed chunk may be at most this many times the file's size (and at
/// least 1 MiB): more is a damaged length field.
pub const MAX_CHUNK_EXPANSION: u64 = 1024;

/// Reads the whole file once with every guard the `mcap` reader has: each chunk decompressed
/// whole within the size limit and its CRC checked before any record in it is parsed. The
/// crate's `MessageStream` sets no size limit and parses a chunk's records as it decompresses
/// them, so a damaged length inside a chunk made it reserve exabytes and abort the process
/// (found by `tests/fuzz_parsers.rs`); after this pass the chunks are known intact.
fn validate(bytes: &[u8]) -> Result<()> {
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let limit = (bytes.len() as u64)
        .saturating_mul(MAX_CHUNK_EXPANSION)
        .max(1 << 20);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_record_length_limit(usize::try_from(limit).unwrap_or(usize::MAX))
            .with_prevalidate_chunk_crcs(true),
    );
    let mut rest = bytes;
    while let Some(event) = reader.next_event() {
        match event.context("the MCAP file is damaged")? {
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
            }
            LinearReadEvent::Record { .. } => {}
        }
    }
    Ok(())
}

/// Decodes MCAP bytes written by [`encode`] (or by any writer following docs/mcap.md).
pub fn decode(bytes: &[u8]) -> Result<RolloutLog> {
    validate(bytes)?;
    let summary = mcap::Summary::read(bytes)
        .context("reading the MCAP summary")?
        .ok_or_else(|| anyhow!("the MCAP file has no summary section (not written by sdt?)"))?;
    let index = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == SCENARIO_METADATA)
        .ok_or_else(|| anyhow!("the MCAP file has no `{SCENARIO_METADATA}` metadata record"))?;
    let mut scenario = mcap::read::metadata(bytes, index)
        .context("reading the scenario metadata")?
        .metadata;
    match scenario.remove("log_format_version").as_deref() {
        // Version 1 logs are version 2 without the Foxglove topics and the joined timeline.
        Some("1" | "2") => {}
        other => bail!(
            "log format version {:?} is not a supported version (1 to {LOG_FORMAT_VERSION})",
            other.map(Cow::from)
        ),
    }
    let mut rollouts: Vec<LoggedRollout> = Vec::new();
    let mut outlines = Vec::new();
    for message in mcap::MessageStream::new(bytes).context("reading MCAP messages")? {
        let message = message.context("reading an MCAP message")?;
        let topic = message.channel.topic.as_str();
        if topic == SCENE_TOPIC {
            outlines.extend(outlines_of(&message.data)?);
            continue;
        }
        if topic != BASE_TOPIC && topic != MODULATED_TOPIC {
            continue;
        }
        if message.channel.message_encoding != "json" {
            bail!(
                "topic {topic}: message encoding {:?}, expected json",
                message.channel.message_encoding
            );
        }
        let step: LogStep = serde_json::from_slice(&message.data).with_context(|| {
            format!(
                "topic {topic}: message {} is not an sdt.RolloutStep",
                message.sequence
            )
        })?;
        if step.rollout >= rollouts.len() {
            rollouts.resize(step.rollout + 1, LoggedRollout::default());
        }
        let r = &mut rollouts[step.rollout];
        if topic == BASE_TOPIC {
            r.base.push(step);
        } else {
            r.modulated.push(step);
        }
    }
    for r in &mut rollouts {
        r.base.sort_by(|a, b| a.t.total_cmp(&b.t));
        r.modulated.sort_by(|a, b| a.t.total_cmp(&b.t));
    }
    Ok(RolloutLog {
        scenario,
        rollouts,
        outlines,
    })
}

/// The obstacle outlines of a scene update (entities other than the rollouts' paths).
fn outlines_of(data: &[u8]) -> Result<Vec<Outline>> {
    let update: serde_json::Value =
        serde_json::from_slice(data).context("a /scene message is not JSON")?;
    let mut out = Vec::new();
    for e in update["entities"].as_array().into_iter().flatten() {
        let id = e["id"].as_str().unwrap_or_default();
        if id.starts_with("rollout/") {
            continue;
        }
        let mut points = Vec::new();
        for line in e["lines"].as_array().into_iter().flatten() {
            for p in line["points"].as_array().into_iter().flatten() {
                match (p["x"].as_f64(), p["y"].as_f64()) {
                    (Some(x), Some(y)) if x.is_finite() && y.is_finite() => points.push([x, y]),
                    _ => bail!("/scene: entity {id} has a point that is not finite x, y"),
                }
            }
        }
        out.push(Outline {
            name: id.to_string(),
            points,
        });
    }
    Ok(out)
}
