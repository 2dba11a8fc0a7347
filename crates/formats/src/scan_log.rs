//! Three-dimensional MCAP logs that open in Foxglove as a 3-D scene (`docs/mcap.md`, "Scan
//! logs"): the scene's primitives and the robot's link meshes (`foxglove.SceneUpdate`), the
//! frames of the robot's links and of the camera (`foxglove.FrameTransforms`), and point
//! clouds (`foxglove.PointCloud`), all in Foxglove's JSON encoding.

use std::collections::BTreeMap;

use anyhow::{Context, Result, bail};
use base64::Engine;
use mcap::records::Metadata;
use serde_json::{Value, json};

use crate::mcap_log::{FRAME_TRANSFORMS_SCHEMA, JsonWriter, Sequenced, json_writer};

/// Version of the scan-log contract.
pub const SCAN_LOG_VERSION: u32 = 1;
/// Topic of the scene's and the robot's entities.
pub const SCENE_TOPIC: &str = "/scene";
/// Topic of the frames' transforms.
pub const TF_TOPIC: &str = "/tf";
/// Topic of each frame's raw camera cloud (world frame).
pub const POINTS_TOPIC: &str = "/camera/points";
/// Topic of the merged, filtered, downsampled cloud after each frame (world frame).
pub const MERGED_TOPIC: &str = "/cloud/merged";
/// Metadata record with the log's description.
pub const SCAN_METADATA: &str = "scan";

/// The JSON schema of the `foxglove.SceneUpdate` messages of scan logs: entities with cubes,
/// spheres, cylinders and triangle lists, with Foxglove's field names.
pub const SCENE_UPDATE_3D_SCHEMA: &str = r##"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "foxglove.SceneUpdate",
  "description": "Entities of the 3D scene (sdt's scan logs: cubes, spheres, cylinders, triangle lists and line strips).",
  "type": "object",
  "$defs": {
    "time": {"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}, "required": ["sec", "nsec"]},
    "vector3": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}, "required": ["x", "y", "z"]},
    "pose": {"type": "object", "properties": {"position": {"$ref": "#/$defs/vector3"}, "orientation": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}, "required": ["x", "y", "z", "w"]}}, "required": ["position", "orientation"]},
    "color": {"type": "object", "properties": {"r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}, "required": ["r", "g", "b", "a"]},
    "sized": {"type": "object", "properties": {"pose": {"$ref": "#/$defs/pose"}, "size": {"$ref": "#/$defs/vector3"}, "color": {"$ref": "#/$defs/color"}}, "required": ["pose", "size", "color"]}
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
        "cubes": {"type": "array", "items": {"$ref": "#/$defs/sized"}},
        "spheres": {"type": "array", "items": {"$ref": "#/$defs/sized"}},
        "cylinders": {"type": "array", "items": {"type": "object", "properties": {"pose": {"$ref": "#/$defs/pose"}, "size": {"$ref": "#/$defs/vector3"}, "bottom_scale": {"type": "number"}, "top_scale": {"type": "number"}, "color": {"$ref": "#/$defs/color"}}, "required": ["pose", "size", "bottom_scale", "top_scale", "color"]}},
        "triangles": {"type": "array", "items": {"type": "object", "properties": {"pose": {"$ref": "#/$defs/pose"}, "points": {"type": "array", "items": {"$ref": "#/$defs/vector3"}}, "color": {"$ref": "#/$defs/color"}, "colors": {"type": "array"}, "indices": {"type": "array", "items": {"type": "integer"}}}, "required": ["pose", "points", "color", "colors", "indices"]}},
        "lines": {"type": "array", "items": {"type": "object", "properties": {"type": {"type": "integer", "description": "0: a line strip."}, "pose": {"$ref": "#/$defs/pose"}, "thickness": {"type": "number"}, "scale_invariant": {"type": "boolean"}, "points": {"type": "array", "items": {"$ref": "#/$defs/vector3"}}, "color": {"$ref": "#/$defs/color"}, "colors": {"type": "array"}, "indices": {"type": "array", "items": {"type": "integer"}}}, "required": ["type", "pose", "thickness", "scale_invariant", "points", "color", "colors", "indices"]}}
      },
      "required": ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", "cubes", "spheres", "cylinders", "triangles", "lines"]
    }}
  },
  "required": ["deletions", "entities"]
}"##;

/// The JSON schema of the `foxglove.PointCloud` messages of scan logs: `x, y, z` as float32,
/// 12 bytes a point, little-endian, base64 in JSON.
pub const POINT_CLOUD_SCHEMA: &str = r##"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "foxglove.PointCloud",
  "description": "A point cloud (sdt: fields x, y, z as float32, point_stride 12, in the frame world).",
  "type": "object",
  "properties": {
    "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}, "required": ["sec", "nsec"]},
    "frame_id": {"type": "string"},
    "pose": {"type": "object"},
    "point_stride": {"type": "integer"},
    "fields": {"type": "array", "items": {"type": "object", "properties": {"name": {"type": "string"}, "offset": {"type": "integer"}, "type": {"type": "integer", "description": "7 FLOAT32"}}, "required": ["name", "offset", "type"]}},
    "data": {"type": "string", "contentEncoding": "base64"}
  },
  "required": ["timestamp", "frame_id", "pose", "point_stride", "fields", "data"]
}"##;

/// A rigid pose: position (m) and unit quaternion `[x, y, z, w]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position.
    pub position: [f64; 3],
    /// Orientation `[x, y, z, w]`.
    pub orientation: [f64; 4],
}

impl Pose {
    /// At `position`, not turned.
    pub fn at(position: [f64; 3]) -> Self {
        Self {
            position,
            orientation: [0.0, 0.0, 0.0, 1.0],
        }
    }

    fn finite(&self) -> bool {
        self.position
            .iter()
            .chain(&self.orientation)
            .all(|v| v.is_finite())
    }
}

/// One primitive of an entity, in the entity's frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Primitive {
    /// A box of these full sizes, centred at the pose.
    Cube {
        /// Where.
        pose: Pose,
        /// Full extents along the pose's axes (m).
        size: [f64; 3],
    },
    /// A ball.
    Sphere {
        /// Where.
        pose: Pose,
        /// Diameter (m).
        diameter: f64,
    },
    /// A cylinder along the pose's z axis, centred at the pose.
    Cylinder {
        /// Where.
        pose: Pose,
        /// Diameter (m).
        diameter: f64,
        /// Height (m).
        height: f64,
    },
    /// A triangle list (every three points one triangle).
    Triangles {
        /// The vertices, three per triangle, in the entity's frame.
        points: Vec<[f64; 3]>,
    },
    /// A line strip through the points (a path).
    Line {
        /// The points in order, in the entity's frame.
        points: Vec<[f64; 3]>,
        /// Thickness (m).
        thickness: f64,
    },
}

/// A named thing in the 3-D scene, drawn in one colour in its frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Entity {
    /// Unique id, e.g. `scene/door/panel` or `robot/panda_link3`.
    pub id: String,
    /// The frame its primitives are in (a robot link's frame moves with `/tf`).
    pub frame: String,
    /// Colour `[r, g, b, a]` in `[0, 1]`.
    pub color: [f64; 4],
    /// Its primitives.
    pub primitives: Vec<Primitive>,
}

/// A transform `parent_from_child`.
#[derive(Debug, Clone, PartialEq)]
pub struct Transform {
    /// Parent frame.
    pub parent: String,
    /// Child frame.
    pub child: String,
    /// `parent_from_child`.
    pub pose: Pose,
}

/// One step of a scan: where every frame is, the camera's cloud and the merged cloud after it.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanFrame {
    /// Time (s) since the log's start.
    pub t: f64,
    /// The frames' transforms at `t`.
    pub transforms: Vec<Transform>,
    /// The camera's raw cloud (world frame).
    pub points: Vec<[f64; 3]>,
    /// The merged cloud after this frame (world frame).
    pub merged: Vec<[f64; 3]>,
    /// Entities published (or replaced, by id) at this frame's time: what changes during a
    /// rollout (the executed path so far, the nearest point).
    pub entities: Vec<Entity>,
    /// A JSON record of the frame on [`ScanLog::records`]'s topic (a rollout's step).
    pub record: Option<Value>,
}

/// A scan log.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScanLog {
    /// Key-value description (written as the `scan` metadata record).
    pub metadata: BTreeMap<String, String>,
    /// The entities, published once at time 0.
    pub entities: Vec<Entity>,
    /// The frames, in time order.
    pub frames: Vec<ScanFrame>,
    /// The topic and JSON schema (title, text) of the frames' records, if they have any.
    pub records: Option<RecordChannel>,
}

/// The channel of per-frame JSON records.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordChannel {
    /// Topic, e.g. `/rollout/cycle`.
    pub topic: String,
    /// The schema's name.
    pub schema_name: String,
    /// The JSON schema's text.
    pub schema: String,
}

/// The fixed frame of scan logs.
pub const WORLD: &str = "world";

fn time(t_ns: u64) -> Value {
    json!({"sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000})
}

fn v3(v: &[f64; 3]) -> Value {
    json!({"x": v[0], "y": v[1], "z": v[2]})
}

fn pose(p: &Pose) -> Value {
    let [x, y, z, w] = p.orientation;
    json!({"position": v3(&p.position), "orientation": {"x": x, "y": y, "z": z, "w": w}})
}

fn entity(e: &Entity, t_ns: u64) -> Value {
    let [r, g, b, a] = e.color;
    let color = json!({"r": r, "g": g, "b": b, "a": a});
    let (mut cubes, mut spheres, mut cylinders, mut triangles, mut lines) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for p in &e.primitives {
        match p {
            Primitive::Cube { pose: at, size } => {
                cubes.push(json!({"pose": pose(at), "size": v3(size), "color": color}));
            }
            Primitive::Sphere { pose: at, diameter } => spheres.push(json!({
                "pose": pose(at), "size": v3(&[*diameter; 3]), "color": color
            })),
            Primitive::Cylinder {
                pose: at,
                diameter,
                height,
            } => cylinders.push(json!({
                "pose": pose(at),
                "size": v3(&[*diameter, *diameter, *height]),
                "bottom_scale": 1.0,
                "top_scale": 1.0,
                "color": color
            })),
            Primitive::Triangles { points } => triangles.push(json!({
                "pose": pose(&Pose::at([0.0; 3])),
                "points": points.iter().map(v3).collect::<Vec<_>>(),
                "color": color,
                "colors": [],
                "indices": []
            })),
            Primitive::Line { points, thickness } => lines.push(json!({
                "type": 0,
                "pose": pose(&Pose::at([0.0; 3])),
                "thickness": thickness,
                "scale_invariant": false,
                "points": points.iter().map(v3).collect::<Vec<_>>(),
                "color": color,
                "colors": [],
                "indices": []
            })),
        }
    }
    json!({
        "timestamp": time(t_ns),
        "frame_id": e.frame,
        "id": e.id,
        "lifetime": time(0),
        "frame_locked": e.frame != WORLD,
        "metadata": [],
        "cubes": cubes,
        "spheres": spheres,
        "cylinders": cylinders,
        "triangles": triangles,
        "lines": lines
    })
}

fn cloud(t_ns: u64, points: &[[f64; 3]]) -> Value {
    let mut data = Vec::with_capacity(points.len() * 12);
    for p in points {
        for c in p {
            data.extend_from_slice(&(*c as f32).to_le_bytes());
        }
    }
    json!({
        "timestamp": time(t_ns),
        "frame_id": WORLD,
        "pose": pose(&Pose::at([0.0; 3])),
        "point_stride": 12,
        "fields": [
            {"name": "x", "offset": 0, "type": 7},
            {"name": "y", "offset": 4, "type": 7},
            {"name": "z", "offset": 8, "type": 7}
        ],
        "data": base64::engine::general_purpose::STANDARD.encode(&data)
    })
}

fn check_entity(e: &Entity) -> Result<()> {
    for p in &e.primitives {
        let ok = match p {
            Primitive::Cube { pose, size } => pose.finite() && size.iter().all(|v| v.is_finite()),
            Primitive::Sphere { pose, diameter } => pose.finite() && diameter.is_finite(),
            Primitive::Cylinder {
                pose,
                diameter,
                height,
            } => pose.finite() && diameter.is_finite() && height.is_finite(),
            Primitive::Triangles { points } => {
                points.len() % 3 == 0 && points.iter().flatten().all(|v| v.is_finite())
            }
            Primitive::Line { points, thickness } => {
                thickness.is_finite() && points.iter().flatten().all(|v| v.is_finite())
            }
        };
        if !ok {
            bail!("entity {} has a non-finite or malformed primitive", e.id);
        }
    }
    Ok(())
}

fn check(log: &ScanLog) -> Result<()> {
    let mut ids = std::collections::BTreeSet::new();
    for e in &log.entities {
        if !ids.insert(&e.id) {
            bail!("entity id {} is used twice", e.id);
        }
        check_entity(e)?;
    }
    let mut last = 0.0;
    for (k, f) in log.frames.iter().enumerate() {
        if !(f.t.is_finite() && f.t >= last) {
            bail!("frame {k}: time {} is not finite or goes back", f.t);
        }
        last = f.t;
        let finite = f.transforms.iter().all(|t| t.pose.finite())
            && f.points
                .iter()
                .chain(&f.merged)
                .flatten()
                .all(|v| v.is_finite());
        if !finite {
            bail!("frame {k} has a non-finite transform or point");
        }
        for e in &f.entities {
            check_entity(e)?;
        }
        if f.record.is_some() && log.records.is_none() {
            bail!("frame {k} has a record but the log has no record channel");
        }
    }
    Ok(())
}

/// Encodes a scan log as MCAP bytes (zstd-compressed chunks, indexed): `/scene` at time 0,
/// then per frame `/tf`, `/camera/points` and `/cloud/merged` at the frame's time, with the
/// frame's entity updates on `/scene` and its record on the records' topic where it has them.
pub fn encode_scan(log: &ScanLog) -> Result<Vec<u8>> {
    check(log)?;
    let mut writer = json_writer()?;
    let none = BTreeMap::new();
    let scene_schema = writer.add_schema(
        "foxglove.SceneUpdate",
        "jsonschema",
        SCENE_UPDATE_3D_SCHEMA.as_bytes(),
    )?;
    let tf_schema = writer.add_schema(
        "foxglove.FrameTransforms",
        "jsonschema",
        FRAME_TRANSFORMS_SCHEMA.as_bytes(),
    )?;
    let cloud_schema = writer.add_schema(
        "foxglove.PointCloud",
        "jsonschema",
        POINT_CLOUD_SCHEMA.as_bytes(),
    )?;
    let scene = writer.add_channel(scene_schema, SCENE_TOPIC, "json", &none)?;
    let tf = writer.add_channel(tf_schema, TF_TOPIC, "json", &none)?;
    let points = writer.add_channel(cloud_schema, POINTS_TOPIC, "json", &none)?;
    let merged = writer.add_channel(cloud_schema, MERGED_TOPIC, "json", &none)?;
    let records = match &log.records {
        Some(r) => {
            let schema = writer.add_schema(&r.schema_name, "jsonschema", r.schema.as_bytes())?;
            Some(writer.add_channel(schema, &r.topic, "json", &none)?)
        }
        None => None,
    };
    let mut metadata = log.metadata.clone();
    metadata.insert("scan_log_version".into(), SCAN_LOG_VERSION.to_string());
    writer.write_metadata(&Metadata {
        name: SCAN_METADATA.into(),
        metadata,
    })?;
    let mut sequenced = Sequenced::default();
    let mut write = |writer: &mut JsonWriter, channel: u16, time: u64, message: &Value| {
        sequenced.write(writer, channel, time, &serde_json::to_vec(message)?)
    };
    let entities: Vec<Value> = log.entities.iter().map(|e| entity(e, 0)).collect();
    write(
        &mut writer,
        scene,
        0,
        &json!({"deletions": [], "entities": entities}),
    )?;
    for f in &log.frames {
        let t_ns = (f.t * 1e9).round() as u64;
        let transforms: Vec<Value> = f
            .transforms
            .iter()
            .map(|t| {
                let [x, y, z, w] = t.pose.orientation;
                json!({
                    "timestamp": time(t_ns),
                    "parent_frame_id": t.parent,
                    "child_frame_id": t.child,
                    "translation": v3(&t.pose.position),
                    "rotation": {"x": x, "y": y, "z": z, "w": w}
                })
            })
            .collect();
        write(&mut writer, tf, t_ns, &json!({ "transforms": transforms }))?;
        write(&mut writer, points, t_ns, &cloud(t_ns, &f.points))?;
        write(&mut writer, merged, t_ns, &cloud(t_ns, &f.merged))?;
        if !f.entities.is_empty() {
            let entities: Vec<Value> = f.entities.iter().map(|e| entity(e, t_ns)).collect();
            write(
                &mut writer,
                scene,
                t_ns,
                &json!({"deletions": [], "entities": entities}),
            )?;
        }
        if let (Some(channel), Some(record)) = (records, &f.record) {
            write(&mut writer, channel, t_ns, record)?;
        }
    }
    writer.finish().context("finishing the MCAP file")?;
    Ok(writer.into_inner().into_inner())
}

/// The points of a `foxglove.PointCloud` JSON message as this module writes it (`x, y, z`
/// float32 at offsets 0, 4, 8, stride 12): what a reader of the log does.
pub fn cloud_points(message: &[u8]) -> Result<Vec<[f32; 3]>> {
    let v: Value = serde_json::from_slice(message).context("a point cloud message")?;
    if v["point_stride"] != 12 {
        bail!("point_stride is {}, not 12", v["point_stride"]);
    }
    let data = base64::engine::general_purpose::STANDARD
        .decode(v["data"].as_str().context("data is not a string")?)
        .context("data is not base64")?;
    if data.len() % 12 != 0 {
        bail!(
            "{} bytes of data is not a whole number of points",
            data.len()
        );
    }
    Ok(data
        .chunks_exact(12)
        .map(|c| {
            let f = |k: usize| f32::from_le_bytes([c[k], c[k + 1], c[k + 2], c[k + 3]]);
            [f(0), f(4), f(8)]
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log() -> ScanLog {
        ScanLog {
            metadata: BTreeMap::new(),
            entities: vec![Entity {
                id: "scene/box".into(),
                frame: WORLD.into(),
                color: [1.0, 0.0, 0.0, 1.0],
                primitives: vec![Primitive::Cube {
                    pose: Pose::at([0.1, 0.2, 0.3]),
                    size: [1.0, 2.0, 3.0],
                }],
            }],
            frames: vec![ScanFrame {
                t: 0.5,
                transforms: vec![],
                points: vec![[1.0, -2.0, 0.25], [0.5, 0.0, 3.0]],
                merged: vec![[1.0, -2.0, 0.25]],
                entities: vec![],
                record: None,
            }],
            records: None,
        }
    }

    #[test]
    fn clouds_read_back_and_bad_logs_are_refused() {
        let bytes = encode_scan(&log()).unwrap();
        let clouds: Vec<Vec<[f32; 3]>> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .filter(|m| m.channel.topic == POINTS_TOPIC)
            .map(|m| cloud_points(&m.data).unwrap())
            .collect();
        assert_eq!(clouds, vec![vec![[1.0, -2.0, 0.25], [0.5, 0.0, 3.0]]]);
        assert!(cloud_points(br#"{"point_stride": 16, "data": ""}"#).is_err());
        assert!(cloud_points(br#"{"point_stride": 12, "data": "AAAA"}"#).is_err());
        let mut twice = log();
        twice.entities.push(twice.entities[0].clone());
        assert!(encode_scan(&twice).is_err());
        let mut nan = log();
        nan.frames[0].points[0][1] = f64::NAN;
        assert!(encode_scan(&nan).is_err());
        let mut back = log();
        back.frames.push(ScanFrame {
            t: 0.1,
            ..back.frames[0].clone()
        });
        assert!(encode_scan(&back).is_err());
        let mut ragged = log();
        ragged.entities[0].primitives = vec![Primitive::Triangles {
            points: vec![[0.0; 3]; 4],
        }];
        assert!(encode_scan(&ragged).is_err());
    }

    #[test]
    fn frame_updates_and_records_are_written_at_their_frames_time() {
        let mut log = log();
        let path = Entity {
            id: "path/executed".into(),
            frame: WORLD.into(),
            color: [0.0, 0.0, 1.0, 1.0],
            primitives: vec![Primitive::Line {
                points: vec![[0.0; 3], [0.1, 0.2, 0.3]],
                thickness: 0.005,
            }],
        };
        log.frames[0].entities.push(path.clone());
        log.frames[0].record = Some(json!({"t": 0.5, "q": [1.0, 2.0]}));
        // A record without a channel is refused.
        assert!(encode_scan(&log).is_err());
        log.records = Some(RecordChannel {
            topic: "/rollout/cycle".into(),
            schema_name: "sdt.Cycle".into(),
            schema: r#"{"type": "object"}"#.into(),
        });
        let bytes = encode_scan(&log).unwrap();
        let messages: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        let scene: Vec<_> = messages
            .iter()
            .filter(|m| m.channel.topic == SCENE_TOPIC)
            .collect();
        assert_eq!(scene.len(), 2);
        assert_eq!(scene[1].log_time, 500_000_000);
        let update: Value = serde_json::from_slice(&scene[1].data).unwrap();
        let line = &update["entities"][0]["lines"][0];
        assert_eq!(line["type"], 0);
        assert_eq!(line["points"][1]["y"], 0.2);
        let record = messages
            .iter()
            .find(|m| m.channel.topic == "/rollout/cycle")
            .unwrap();
        assert_eq!(record.log_time, 500_000_000);
        let v: Value = serde_json::from_slice(&record.data).unwrap();
        assert_eq!(v["q"][1], 2.0);
        // A non-finite path point is refused.
        let mut bad = log.clone();
        bad.frames[0].entities[0].primitives = vec![Primitive::Line {
            points: vec![[f64::NAN; 3]],
            thickness: 0.005,
        }];
        assert!(encode_scan(&bad).is_err());
    }
}
