//! Writing a recording: one MCAP file per episode, JSON messages on the topics of
//! [`super::topics`].

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use base64::Engine;
use serde_json::{json, Value};

use crate::memory::{map_tokens, Memory};
use crate::nav::{Perception, Timings};
use crate::planner::{frontiers, PlanGrid};
use crate::sim::{expert_action, Environment, Episode, Observation, Pose, Simulator};

use super::topics::{self, schema, STEP_NS};
use super::DataError;

/// Writes JSON messages to an MCAP file, a channel per topic.
pub struct Recorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: HashMap<String, u16>,
    schemas: HashMap<String, u16>,
}

fn b64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

fn stamp(step: u32) -> Value {
    let ns = u64::from(step) * STEP_NS;
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

fn quat_yaw(yaw: f32) -> Value {
    json!({ "x": 0.0, "y": 0.0, "z": (yaw / 2.0).sin(), "w": (yaw / 2.0).cos() })
}

impl Recorder {
    pub fn create(path: &Path) -> Result<Self, DataError> {
        let file = File::create(path).map_err(|e| DataError::file(path, e))?;
        let writer =
            mcap::Writer::new(BufWriter::new(file)).map_err(|e| DataError::file(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            channels: HashMap::new(),
            schemas: HashMap::new(),
        })
    }

    /// Writes `message` on `topic` (schema `schema_name`) at `step`.
    pub fn write(
        &mut self,
        topic: &str,
        schema_name: &str,
        step: u32,
        message: &Value,
    ) -> Result<(), DataError> {
        let err = |e: mcap::McapError| DataError::file(&self.path, e);
        let channel = match self.channels.get(topic) {
            Some(&c) => c,
            None => {
                let s = match self.schemas.get(schema_name) {
                    Some(&s) => s,
                    None => {
                        let s = self
                            .writer
                            .add_schema(schema_name, "jsonschema", schema(schema_name).as_bytes())
                            .map_err(err)?;
                        self.schemas.insert(schema_name.to_string(), s);
                        s
                    }
                };
                let c = self
                    .writer
                    .add_channel(s, topic, "json", &BTreeMap::new())
                    .map_err(err)?;
                self.channels.insert(topic.to_string(), c);
                c
            }
        };
        let t = u64::from(step) * STEP_NS;
        let data = serde_json::to_vec(message).map_err(|e| DataError::file(&self.path, e))?;
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: step,
                    log_time: t,
                    publish_time: t,
                },
                &data,
            )
            .map_err(err)
    }

    pub fn finish(mut self) -> Result<(), DataError> {
        self.writer
            .finish()
            .map(|_| ())
            .map_err(|e| DataError::file(&self.path, e))
    }

    /// The messages of one observed step: the frames, calibration, transforms, pose,
    /// detections, the map tokens and the frontiers of the memory after the update.
    fn observation(
        &mut self,
        obs: &Observation,
        memory: &Memory,
        token_size: f32,
        frontier_grid: &PlanGrid,
    ) -> Result<(), DataError> {
        let s = obs.step;
        let ts = stamp(s);
        let Pose { x, y, yaw } = obs.pose;
        self.write(
            topics::POSE,
            "foxglove.PoseInFrame",
            s,
            &json!({
                "timestamp": ts, "frame_id": "world",
                "pose": { "position": { "x": x, "y": y, "z": 0.0 }, "orientation": quat_yaw(yaw) }
            }),
        )?;
        self.write(
            topics::TF,
            "foxglove.FrameTransform",
            s,
            &json!({
                "timestamp": ts, "parent_frame_id": "world", "child_frame_id": "base_link",
                "translation": { "x": x, "y": y, "z": 0.0 }, "rotation": quat_yaw(yaw)
            }),
        )?;
        for f in &obs.frames {
            let k = &f.intrinsics;
            let frame_id = format!("camera_{}", f.name);
            let t = f.camera_to_robot.translation.vector;
            let q = f.camera_to_robot.rotation;
            self.write(
                topics::TF,
                "foxglove.FrameTransform",
                s,
                &json!({
                    "timestamp": ts, "parent_frame_id": "base_link", "child_frame_id": frame_id,
                    "translation": { "x": t.x, "y": t.y, "z": t.z },
                    "rotation": { "x": q.i, "y": q.j, "z": q.k, "w": q.w }
                }),
            )?;
            let (w, h) = (k.width, k.height);
            self.write(
                &format!("/camera/{}/calibration", f.name),
                "foxglove.CameraCalibration",
                s,
                &json!({
                    "timestamp": ts, "frame_id": frame_id, "width": w, "height": h,
                    "distortion_model": "plumb_bob", "D": [0.0, 0.0, 0.0, 0.0, 0.0],
                    "K": [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
                    "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                    "P": [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
                }),
            )?;
            let image = |encoding: &str, step: usize, data: &[u8]| {
                json!({
                    "timestamp": ts, "frame_id": frame_id, "width": w, "height": h,
                    "encoding": encoding, "step": step, "data": b64(data)
                })
            };
            let depth: Vec<u8> = f.depth.iter().flat_map(|d| d.to_le_bytes()).collect();
            self.write(
                &format!("/camera/{}/depth", f.name),
                "foxglove.RawImage",
                s,
                &image("32FC1", 4 * w, &depth),
            )?;
            self.write(
                &format!("/camera/{}/rgb", f.name),
                "foxglove.RawImage",
                s,
                &image("rgb8", 3 * w, &f.rgb),
            )?;
            if let Some(ids) = &f.instances {
                let sem: Vec<u8> = ids
                    .iter()
                    .flat_map(|&i| (i.min(65535) as u16).to_le_bytes())
                    .collect();
                self.write(
                    &format!("/camera/{}/semantics", f.name),
                    "foxglove.RawImage",
                    s,
                    &image("mono16", 2 * w, &sem),
                )?;
            }
        }
        let dets: Vec<Value> = obs.detections.iter().map(|d| {
            let px: Vec<u8> = d.pixels.iter().flat_map(|p| p.to_le_bytes()).collect();
            json!({ "view": d.view, "category": d.category, "confidence": d.confidence, "pixels": b64(&px) })
        }).collect();
        self.write(
            topics::DETECTIONS,
            "glam.Detections",
            s,
            &json!({ "step": s, "detections": dets }),
        )?;
        let tokens = map_tokens(&memory.voxels, token_size);
        let d = memory.voxels.d_f;
        let mut data = Vec::with_capacity(tokens.centers.len() * (3 + d) * 4);
        for (c, f) in tokens
            .centers
            .iter()
            .zip(tokens.features.chunks_exact(d.max(1)))
        {
            c.iter()
                .chain(f)
                .for_each(|v| data.extend_from_slice(&v.to_le_bytes()));
        }
        let mut fields = vec![
            json!({"name": "x", "offset": 0, "type": 7}),
            json!({"name": "y", "offset": 4, "type": 7}),
            json!({"name": "z", "offset": 8, "type": 7}),
        ];
        fields.extend(
            (0..d).map(|j| json!({ "name": format!("f{j}"), "offset": 12 + 4 * j, "type": 7 })),
        );
        self.write(topics::TOKENS, "foxglove.PointCloud", s, &json!({
            "timestamp": ts, "frame_id": "world",
            "pose": { "position": { "x": 0.0, "y": 0.0, "z": 0.0 }, "orientation": quat_yaw(0.0) },
            "point_stride": (3 + d) * 4, "fields": fields, "data": b64(&data),
            "token_size": token_size
        }))?;
        let f: Vec<Value> = frontiers(frontier_grid, 4)
            .iter()
            .map(|f| {
                json!({
                    "centroid": f.centroid, "target": f.target, "cells": f.cells.len()
                })
            })
            .collect();
        self.write(
            topics::FRONTIERS,
            "glam.Frontiers",
            s,
            &json!({ "step": s, "frontiers": f }),
        )
    }
}

/// Records the simulator's expert on `episode`; see [`record_episode`].
pub fn record_expert(
    sim: &mut Simulator,
    episode: &Episode,
    perception: &mut Perception,
    memory: Memory,
    token_size: f32,
    path: &Path,
) -> Result<u32, DataError> {
    record_episode(
        sim,
        episode,
        perception,
        memory,
        token_size,
        path,
        &mut |sim, _| Ok(expert_action(sim)),
    )
}

/// Records `episode` into `path` with `act` choosing each action (from the simulator, for the
/// expert, or from the observation, for an agent), with `perception` updating a fresh `memory`
/// as an agent's does, for the derived map features. Returns the number of steps recorded.
pub fn record_episode(
    sim: &mut Simulator,
    episode: &Episode,
    perception: &mut Perception,
    mut memory: Memory,
    token_size: f32,
    path: &Path,
    act: &mut dyn FnMut(&Simulator, &Observation) -> Result<crate::sim::Action, DataError>,
) -> Result<u32, DataError> {
    let mut rec = Recorder::create(path)?;
    rec.write(
        topics::EPISODE,
        "glam.Episode",
        0,
        &serde_json::to_value(episode).map_err(|e| DataError::file(path, e))?,
    )?;
    let mut obs = sim.reset(episode)?;
    let mut visited = vec![];
    loop {
        perception.update(
            &mut memory,
            &obs,
            u64::from(obs.step),
            &mut Timings::default(),
        )?;
        visited.push([obs.pose.x, obs.pose.y]);
        let (lo, hi) = sim.scene().map_or(([0.0; 2], [1.0; 2]), |s| {
            ([-1.0, -1.0], [s.size[0] + 1.0, s.size[1] + 1.0])
        });
        let grid = PlanGrid::from_voxels(&memory.voxels, lo, hi, [0.1, 1.5], 0.18, &visited);
        rec.observation(&obs, &memory, token_size, &grid)?;
        if obs.done {
            break;
        }
        let action = act(sim, &obs)?;
        rec.write(
            topics::ACTION,
            "glam.Action",
            obs.step,
            &json!({ "step": obs.step, "action": action }),
        )?;
        obs = sim.step(action)?;
    }
    let steps = obs.step + 1;
    rec.finish()?;
    Ok(steps)
}
