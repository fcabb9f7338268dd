//! Writing a recording: one MCAP file per episode, on the topics of [`super::topics`]: Foxglove's
//! schemas in protobuf, the engine's own messages in JSON, chunks compressed with zstd.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use base64::Engine;
use serde_json::{json, Value};

use crate::planner::{frontiers, GridConfig, PlanGrid};
use crate::robot::{Environment, Observation, Pose};
use crate::sim::{expert_action, expert_walk, Episode, Simulator};
use crate::tokens::StepTokens;

use super::foxglove::{self as fg, Message};
use super::topics::{self, schema, semantic_code, STEP_NS};
use super::DataError;
use crate::nav::{digest, MapConfig};

/// How a channel's messages are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// JSON, with a JSON Schema ([`topics::schema`]).
    Json,
    /// Protobuf, with a `FileDescriptorSet` ([`fg::descriptor_set`]).
    Protobuf,
}

/// Writes messages to an MCAP file, a channel per topic.
pub struct Recorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: HashMap<String, u16>,
    schemas: HashMap<String, u16>,
}

fn stamp(step: u32) -> Option<fg::Timestamp> {
    let ns = u64::from(step) * STEP_NS;
    Some(fg::Timestamp {
        seconds: (ns / 1_000_000_000) as i64,
        nanos: (ns % 1_000_000_000) as i32,
    })
}

fn vec3(x: f32, y: f32, z: f32) -> Option<fg::Vector3> {
    Some(fg::Vector3 {
        x: x.into(),
        y: y.into(),
        z: z.into(),
    })
}

fn quat_yaw(yaw: f32) -> Option<fg::Quaternion> {
    Some(fg::Quaternion {
        x: 0.0,
        y: 0.0,
        z: (yaw / 2.0).sin().into(),
        w: (yaw / 2.0).cos().into(),
    })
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

    /// Writes the encoded message `data` on `topic` (schema `schema_name`, in `encoding`) at
    /// `step`.
    pub fn write_bytes(
        &mut self,
        topic: &str,
        schema_name: &str,
        encoding: Encoding,
        step: u32,
        data: &[u8],
    ) -> Result<(), DataError> {
        let err = |e: mcap::McapError| DataError::file(&self.path, e);
        let channel = match self.channels.get(topic) {
            Some(&c) => c,
            None => {
                let (schema_encoding, message_encoding, schema_data) = match encoding {
                    Encoding::Json => ("jsonschema", "json", schema(schema_name).into_bytes()),
                    Encoding::Protobuf => (
                        "protobuf",
                        "protobuf",
                        fg::descriptor_set(schema_name).ok_or_else(|| {
                            DataError::file(
                                &self.path,
                                format!("{schema_name} is not a protobuf schema of the recorder"),
                            )
                        })?,
                    ),
                };
                let s = match self.schemas.get(schema_name) {
                    Some(&s) => s,
                    None => {
                        let s = self
                            .writer
                            .add_schema(schema_name, schema_encoding, &schema_data)
                            .map_err(err)?;
                        self.schemas.insert(schema_name.to_string(), s);
                        s
                    }
                };
                let c = self
                    .writer
                    .add_channel(s, topic, message_encoding, &BTreeMap::new())
                    .map_err(err)?;
                self.channels.insert(topic.to_string(), c);
                c
            }
        };
        let t = u64::from(step) * STEP_NS;
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: step,
                    log_time: t,
                    publish_time: t,
                },
                data,
            )
            .map_err(err)
    }

    /// Writes `message` as JSON on `topic` (schema `schema_name`) at `step`.
    pub fn write(
        &mut self,
        topic: &str,
        schema_name: &str,
        step: u32,
        message: &Value,
    ) -> Result<(), DataError> {
        let data = serde_json::to_vec(message).map_err(|e| DataError::file(&self.path, e))?;
        self.write_bytes(topic, schema_name, Encoding::Json, step, &data)
    }

    /// Writes a Foxglove `message` in protobuf on `topic` (schema `schema_name`) at `step`.
    pub fn write_proto(
        &mut self,
        topic: &str,
        schema_name: &str,
        step: u32,
        message: &impl Message,
    ) -> Result<(), DataError> {
        self.write_bytes(
            topic,
            schema_name,
            Encoding::Protobuf,
            step,
            &message.encode_to_vec(),
        )
    }

    pub fn finish(mut self) -> Result<(), DataError> {
        self.writer
            .finish()
            .map(|_| ())
            .map_err(|e| DataError::file(&self.path, e))
    }

    /// The messages of one observed step: the frames, calibration, transforms, pose and
    /// detections; the map check (`tokens`, the memory's after the update), the tokens new at
    /// this step as a point cloud, and the frontiers.
    fn observation(
        &mut self,
        obs: &Observation,
        tokens: &StepTokens,
        new_tokens: &[[f32; 3]],
        frontier_grid: &PlanGrid,
    ) -> Result<(), DataError> {
        let s = obs.step;
        let path = self.path.clone();
        let path = path.as_path();
        let Pose { x, y, yaw } = obs.pose;
        let pose = Some(fg::Pose {
            position: vec3(x, y, 0.0),
            orientation: quat_yaw(yaw),
        });
        self.write_proto(
            topics::POSE,
            "foxglove.PoseInFrame",
            s,
            &fg::PoseInFrame {
                timestamp: stamp(s),
                frame_id: "world".into(),
                pose,
            },
        )?;
        self.write_proto(
            topics::TF,
            "foxglove.FrameTransform",
            s,
            &fg::FrameTransform {
                timestamp: stamp(s),
                parent_frame_id: "world".into(),
                child_frame_id: "base_link".into(),
                translation: vec3(x, y, 0.0),
                rotation: quat_yaw(yaw),
            },
        )?;
        for f in &obs.frames {
            let k = &f.intrinsics;
            let frame_id = format!("camera_{}", f.name);
            let t = f.camera_to_robot.translation.vector;
            let q = f.camera_to_robot.rotation;
            self.write_proto(
                topics::TF,
                "foxglove.FrameTransform",
                s,
                &fg::FrameTransform {
                    timestamp: stamp(s),
                    parent_frame_id: "base_link".into(),
                    child_frame_id: frame_id.clone(),
                    translation: vec3(t.x, t.y, t.z),
                    rotation: Some(fg::Quaternion {
                        x: q.i.into(),
                        y: q.j.into(),
                        z: q.k.into(),
                        w: q.w.into(),
                    }),
                },
            )?;
            let (w, h) = (k.width as u32, k.height as u32);
            let (fx, fy, cx, cy) = (k.fx.into(), k.fy.into(), k.cx.into(), k.cy.into());
            self.write_proto(
                &topics::camera(&f.name, "calibration"),
                "foxglove.CameraCalibration",
                s,
                &fg::CameraCalibration {
                    timestamp: stamp(s),
                    frame_id: frame_id.clone(),
                    width: w,
                    height: h,
                    distortion_model: "plumb_bob".into(),
                    d: vec![0.0; 5],
                    k: vec![fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
                    r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                    p: vec![fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
                },
            )?;
            let mut image = |kind: &str, encoding: &str, bytes_per_pixel: u32, data: Vec<u8>| {
                self.write_proto(
                    &topics::camera(&f.name, kind),
                    "foxglove.RawImage",
                    s,
                    &fg::RawImage {
                        timestamp: stamp(s),
                        frame_id: frame_id.clone(),
                        width: w,
                        height: h,
                        encoding: encoding.into(),
                        step: bytes_per_pixel * w,
                        data,
                    },
                )
            };
            image(
                "depth",
                "32FC1",
                4,
                f.depth.iter().flat_map(|d| d.to_le_bytes()).collect(),
            )?;
            image("rgb", "rgb8", 3, f.rgb.clone())?;
            if let Some(ids) = &f.instances {
                let mut sem = Vec::with_capacity(2 * ids.len());
                for &i in ids {
                    let Some(code) = semantic_code(i) else {
                        let reason = format!("step {s}: instance id {i} has no mono16 code");
                        return Err(DataError::file(path, reason));
                    };
                    sem.extend_from_slice(&code.to_le_bytes());
                }
                image("semantics", "mono16", 2, sem)?;
            }
        }
        let dets: Vec<Value> = obs.detections.iter().map(|d| {
            let px: Vec<u8> = d.pixels.iter().flat_map(|p| p.to_le_bytes()).collect();
            let px = base64::engine::general_purpose::STANDARD.encode(px);
            json!({ "view": d.view, "category": d.category, "confidence": d.confidence, "pixels": px })
        }).collect();
        self.write(
            topics::DETECTIONS,
            "glam.Detections",
            s,
            &json!({ "step": s, "detections": dets }),
        )?;
        self.write(
            topics::MAP_CHECK,
            "glam.MapCheck",
            s,
            &json!({
                "step": s, "pose": [x, y, yaw],
                "tokens": tokens.centers.len(), "digest": digest(tokens)
            }),
        )?;
        let fields = ["x", "y", "z"]
            .iter()
            .enumerate()
            .map(|(j, n)| fg::PackedElementField {
                name: n.to_string(),
                offset: 4 * j as u32,
                r#type: fg::FLOAT32,
            })
            .collect();
        self.write_proto(
            topics::NEW_TOKENS,
            "foxglove.PointCloud",
            s,
            &fg::PointCloud {
                timestamp: stamp(s),
                frame_id: "world".into(),
                pose: Some(fg::Pose {
                    position: vec3(0.0, 0.0, 0.0),
                    orientation: quat_yaw(0.0),
                }),
                point_stride: 12,
                fields,
                data: new_tokens
                    .iter()
                    .flatten()
                    .flat_map(|v| v.to_le_bytes())
                    .collect(),
            },
        )?;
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

/// What a recording holds: its steps and its size on disk.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Recorded {
    pub steps: u32,
    pub bytes: u64,
}

/// Records the simulator's expert on `episode`; see [`record_episode`].
pub fn record_expert(
    sim: &mut Simulator,
    episode: &Episode,
    map: &MapConfig,
    path: &Path,
) -> Result<Recorded, DataError> {
    record_episode(sim, episode, map, path, None, &mut |sim, _| {
        Ok(expert_action(sim))
    })
}

/// Records `episode` into `path` with `act` choosing each action (from the simulator, for the
/// expert, or from the observation, for an agent). The map is the one `map`'s perception builds
/// from the frames in a fresh memory, as an agent's is. With `relabel`, each step also gets the
/// poses of the expert's walk from there over that many actions ([`expert_walk`]), so that an
/// agent's own states can be labelled with the expert's waypoints.
pub fn record_episode(
    sim: &mut Simulator,
    episode: &Episode,
    map: &MapConfig,
    path: &Path,
    relabel: Option<usize>,
    act: &mut dyn FnMut(&Simulator, &Observation) -> Result<crate::robot::Action, DataError>,
) -> Result<Recorded, DataError> {
    let mut rec = Recorder::create(path)?;
    rec.write(
        topics::EPISODE,
        "glam.Episode",
        0,
        &serde_json::to_value(episode).map_err(|e| DataError::file(path, e))?,
    )?;
    let mut obs = sim.reset(episode)?;
    let scene = sim
        .scene()
        .ok_or_else(|| DataError::file(path, "the simulator has no scene to record"))?;
    let map = MapConfig {
        views: obs.frames.iter().map(|f| f.name.clone()).collect(),
        ..map.clone()
    };
    rec.write(
        topics::MAP_CONFIG,
        "glam.MapConfig",
        0,
        &serde_json::to_value(&map).map_err(|e| DataError::file(path, e))?,
    )?;
    let (lo, hi) = ([-1.0, -1.0], [scene.size[0] + 1.0, scene.size[1] + 1.0]);
    let mut perception = map
        .perception(scene)
        .map_err(|e| DataError::file(path, e))?;
    let mut memory = map.memory();
    let mut seen = BTreeSet::new();
    let mut visited = vec![];
    loop {
        perception.update(
            &mut memory,
            &obs,
            u64::from(obs.step),
            &mut Default::default(),
        )?;
        visited.push([obs.pose.x, obs.pose.y]);
        let grid = PlanGrid::from_voxels(&memory.voxels, lo, hi, &GridConfig::default(), &visited);
        let tokens = map.tokens(&memory);
        let new: Vec<[f32; 3]> = tokens
            .centers
            .iter()
            .filter(|c| seen.insert(c.map(f32::to_bits)))
            .copied()
            .collect();
        rec.observation(&obs, &tokens, &new, &grid)?;
        if let Some(horizon) = relabel {
            let poses: Vec<[f32; 3]> = expert_walk(sim, horizon)
                .iter()
                .map(|p| [p.x, p.y, p.yaw])
                .collect();
            rec.write(
                topics::EXPERT_WALK,
                "glam.ExpertWalk",
                obs.step,
                &json!({ "step": obs.step, "poses": poses }),
            )?;
        }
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
    rec.finish()?;
    let bytes = std::fs::metadata(path)
        .map_err(|e| DataError::file(path, e))?
        .len();
    Ok(Recorded {
        steps: obs.step + 1,
        bytes,
    })
}
