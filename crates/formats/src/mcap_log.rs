//! Rollout logs as MCAP files (docs/mcap.md): one JSON message per step on `/rollout/base` and
//! `/rollout/modulated`, a JSON schema for both, and the scenario as a metadata record, so any
//! MCAP reader (Foxglove, the `mcap` CLI, Python) can replay a rollout and recompute its metrics.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::Cursor;

use anyhow::{Context, Result, anyhow, bail};
use mcap::records::{MessageHeader, Metadata};
use serde::{Deserialize, Serialize};

/// Version of the log contract, stored in the `scenario` metadata as `log_format_version`.
pub const LOG_FORMAT_VERSION: u32 = 1;
/// Topic of the rollouts of the skill alone.
pub const BASE_TOPIC: &str = "/rollout/base";
/// Topic of the rollouts of the modulated (obstacle-avoiding) field.
pub const MODULATED_TOPIC: &str = "/rollout/modulated";
/// Name of the schema of both topics.
pub const SCHEMA_NAME: &str = "sdt.RolloutStep";
/// Name of the metadata record holding the scenario.
pub const SCENARIO_METADATA: &str = "scenario";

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

/// A whole log file: the scenario and its rollouts (index = position).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RolloutLog {
    /// The scenario record (string values; numbers and arrays JSON-encoded).
    pub scenario: BTreeMap<String, String>,
    /// The rollouts.
    pub rollouts: Vec<LoggedRollout>,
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

/// Encodes a log as MCAP bytes (zstd-compressed chunks, indexed, with the schema and metadata).
pub fn encode(log: &RolloutLog) -> Result<Vec<u8>> {
    let mut writer = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("")
        .library(concat!("sdt-formats ", env!("CARGO_PKG_VERSION")))
        .create(Cursor::new(Vec::new()))
        .context("starting the MCAP writer")?;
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
    let mut sequence = 0u32;
    for (r, rollout) in log.rollouts.iter().enumerate() {
        // Merge the two topics by time so a player sees them side by side.
        let (mut i, mut j) = (0, 0);
        while i < rollout.base.len() || j < rollout.modulated.len() {
            let take_base = j >= rollout.modulated.len()
                || (i < rollout.base.len() && rollout.base[i].t <= rollout.modulated[j].t);
            let (step, channel, topic) = if take_base {
                i += 1;
                (&rollout.base[i - 1], base, BASE_TOPIC)
            } else {
                j += 1;
                (&rollout.modulated[j - 1], modulated, MODULATED_TOPIC)
            };
            check_step(step, r, topic)?;
            let t = nanos(step.t)?;
            let data = serde_json::to_vec(step)?;
            writer.write_to_known_channel(
                &MessageHeader {
                    channel_id: channel,
                    sequence,
                    log_time: t,
                    publish_time: t,
                },
                &data,
            )?;
            sequence = sequence.wrapping_add(1);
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
        Some(v) if v == LOG_FORMAT_VERSION.to_string() => {}
        other => bail!(
            "log format version {:?} is not the supported version {LOG_FORMAT_VERSION}",
            other.map(Cow::from)
        ),
    }
    let mut rollouts: Vec<LoggedRollout> = Vec::new();
    for message in mcap::MessageStream::new(bytes).context("reading MCAP messages")? {
        let message = message.context("reading an MCAP message")?;
        let topic = message.channel.topic.as_str();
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
    Ok(RolloutLog { scenario, rollouts })
}
