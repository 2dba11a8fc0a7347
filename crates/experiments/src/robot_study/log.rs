//! A rollout as a Foxglove 3-D replay (`docs/mcap.md`, "Robot study logs"): the scan log's
//! scene, robot meshes, `/tf` and clouds, with the held object, the demonstration's and the
//! planned paths, the executed path and the nearest cloud point growing frame by frame, and a
//! record of every cycle with the joints and `Γ_true`.

use std::collections::BTreeMap;

use anyhow::Result;
use formats::scan_log::{Entity, Primitive, RecordChannel, ScanFrame, ScanLog, Transform, WORLD};
use kinematics_panda::{Panda, RobotMeshes, RobotSdf};
use nalgebra::Point3;
use serde_json::json;

use super::{CycleView, Q, Rollout, Stage, TRACKER_SAMPLES};
use crate::scan::{
    coords, link_transforms, log_pose, robot_entities, scene_entities, solid_primitives,
};

/// The records' topic.
pub const CYCLE_TOPIC: &str = "/rollout/cycle";

/// Every how many camera pixels one goes into the log's raw cloud.
pub const LOG_POINT_STRIDE: usize = 4;

/// The JSON schema of the cycle records.
pub const CYCLE_SCHEMA: &str = r##"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "sdt.RobotCycle",
  "description": "One 200 ms control cycle of a robot-study rollout.",
  "type": "object",
  "properties": {
    "t": {"type": "number", "description": "s"},
    "q": {"type": "array", "items": {"type": "number"}, "description": "measured joints (rad)"},
    "reference": {"type": "array", "items": {"type": "number"}, "description": "the reference sent (rad)"},
    "gamma": {"type": ["number", "null"], "description": "smallest Γ the avoidance saw (m over the robot field, rad over the CDF); null: no cloud"},
    "gamma_true": {"type": "number", "description": "Γ_true at the cycle's start (m)"},
    "gamma_true_min": {"type": "number", "description": "smallest Γ_true over the period (m)"},
    "map_points": {"type": "integer"},
    "cloud_points": {"type": "integer"},
    "robot_kept": {"type": "integer"},
    "flags": {"type": "array", "items": {"type": "string"}}
  },
  "required": ["t", "q", "reference", "gamma", "gamma_true", "gamma_true_min", "map_points", "cloud_points", "robot_kept", "flags"]
}"##;

/// Collects a rollout's frames as it runs (its `observe`), then makes the log.
pub struct RolloutLogger<'a> {
    panda: &'a Panda,
    rdf: &'a RobotSdf,
    frames: Vec<ScanFrame>,
}

fn path_entity(id: &str, color: [f64; 4], points: &[Point3<f64>]) -> Entity {
    Entity {
        id: id.into(),
        frame: WORLD.into(),
        color,
        primitives: vec![Primitive::Line {
            points: coords(points.iter().copied()),
            thickness: 0.004,
        }],
    }
}

impl<'a> RolloutLogger<'a> {
    /// A logger for a rollout whose avoidance uses `rdf` (for the nearest point).
    pub fn new(panda: &'a Panda, rdf: &'a RobotSdf) -> Self {
        Self {
            panda,
            rdf,
            frames: Vec::new(),
        }
    }

    /// Takes one cycle.
    pub fn observe(&mut self, v: &CycleView<'_>) {
        let mut transforms = link_transforms(self.panda, v.poses);
        transforms.push(Transform {
            parent: WORLD.into(),
            child: "camera".into(),
            pose: log_pose(&v.world_from_camera),
        });
        let nearest = self
            .rdf
            .cloud_query(self.panda, v.poses, v.cloud)
            .map(|(k, _)| v.cloud[k]);
        let entities = nearest
            .map(|p| Entity {
                id: "cloud/nearest".into(),
                frame: WORLD.into(),
                color: [1.0, 0.1, 0.1, 1.0],
                primitives: vec![Primitive::Sphere {
                    pose: formats::scan_log::Pose::at(p.coords.into()),
                    diameter: 0.03,
                }],
            })
            .into_iter()
            .collect();
        self.frames.push(ScanFrame {
            t: v.cycle.t,
            transforms,
            points: coords(v.points.iter().step_by(LOG_POINT_STRIDE).map(|(p, _)| *p)),
            merged: coords(v.cloud.iter().copied()),
            entities,
            record: None,
        });
    }

    /// The log of `rollout` on `stage`: `metadata` described, the demonstration's path and the
    /// planned one (the skill alone without obstacles) drawn, the executed path and the cycle
    /// records added to the frames.
    pub fn finish(
        mut self,
        stage: &Stage,
        meshes: &RobotMeshes,
        rollout: &Rollout,
        metadata: BTreeMap<String, String>,
        demo_path: &[Point3<f64>],
        planned: Option<&[Point3<f64>]>,
    ) -> Result<ScanLog> {
        let panda = self.panda;
        let mut entities = scene_entities(&stage.scene, &stage.posed);
        entities.extend(robot_entities(panda, meshes));
        if let Some(h) = &stage.script.held {
            let solid = scene::Solid::from_spec("held", &h.shape)?;
            let pose = h.tcp_from_object.isometry();
            entities.push(Entity {
                id: format!("held/{}", h.name),
                frame: "panda_hand_tcp".into(),
                color: [0.3, 0.6, 0.9, 1.0],
                primitives: solid_primitives(&solid, &pose),
            });
        }
        entities.push(path_entity(
            "path/demonstration",
            [0.2, 0.2, 0.2, 1.0],
            demo_path,
        ));
        if let Some(p) = planned {
            entities.push(path_entity("path/planned", [0.1, 0.4, 1.0, 1.0], p));
        }
        let executed = rollout.tcp_path(panda)?;
        // A body the hand turned, where it was at each cycle.
        let followed = match &stage.follow {
            Some(f) => stage
                .scene
                .bodies()
                .iter()
                .position(|b| b.name == f.body)
                .map(|k| (k, f.body.clone())),
            None => None,
        };
        for (k, (frame, cycle)) in self.frames.iter_mut().zip(&rollout.cycles).enumerate() {
            if let (Some((body, name)), Some(angle)) = (&followed, cycle.follow_angle) {
                let mut state = stage.state.clone();
                state.insert(name.clone(), angle);
                let posed = stage.scene.posed(&state)?;
                let mut moved = scene_entities(&stage.scene, &posed);
                frame.entities.push(moved.swap_remove(*body));
            }
            let (from, to) = (
                k * TRACKER_SAMPLES,
                ((k + 1) * TRACKER_SAMPLES).min(rollout.samples.len() - 1),
            );
            let period = &rollout.samples[from..=to.max(from)];
            frame.entities.push(path_entity(
                "path/executed",
                [0.9, 0.5, 0.0, 1.0],
                &executed[..=from],
            ));
            frame.record = Some(json!({
                "t": cycle.t,
                "q": cycle.q,
                "reference": cycle.reference,
                "gamma": if cycle.gamma.is_finite() { json!(cycle.gamma) } else { json!(null) },
                "gamma_true": period[0].gamma_true,
                "gamma_true_min": period.iter().map(|s| s.gamma_true).fold(f64::INFINITY, f64::min),
                "map_points": cycle.map_points,
                "cloud_points": cycle.cloud_points,
                "robot_kept": cycle.robot_kept,
                "flags": cycle.flags,
            }));
        }
        // The last state, where the rollout ended.
        if let Some(last) = rollout.samples.last() {
            let poses = panda.forward_kinematics(&Q::from(last.q));
            let transforms = link_transforms(panda, &poses);
            let t_last = self.frames.last().map_or(0.0, |f| f.t);
            if last.t > t_last {
                self.frames.push(ScanFrame {
                    t: last.t,
                    transforms,
                    points: Vec::new(),
                    merged: self.frames.last().map_or(Vec::new(), |f| f.merged.clone()),
                    entities: vec![path_entity(
                        "path/executed",
                        [0.9, 0.5, 0.0, 1.0],
                        &executed,
                    )],
                    record: None,
                });
            }
        }
        Ok(ScanLog {
            metadata,
            entities,
            frames: self.frames,
            records: Some(RecordChannel {
                topic: CYCLE_TOPIC.into(),
                schema_name: "sdt.RobotCycle".into(),
                schema: CYCLE_SCHEMA.into(),
            }),
        })
    }
}
