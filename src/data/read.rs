//! Reading a recording back: the episode, and per step the robot pose, the action and the map
//! tokens, rebuilt from the recorded frames ([`crate::nav::MapConfig`]) and checked against the digest the
//! recorder wrote. A truncated or corrupt file, or a map that does not rebuild to the recorded
//! one, is an error naming the file (and the topic and step).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde_json::Value;

use crate::robot::{Action, CameraFrame, Intrinsics, Observation, Pose};
use crate::sim::{Episode, Scene};
use crate::tokens::StepTokens;

use super::foxglove::{self as fg, Message};
use super::topics::{self, semantic_id, STEP_NS};
use super::DataError;
use crate::model::FeatureSource;
use crate::nav::{digest, MapConfig};

#[derive(Clone, Debug, PartialEq)]
pub struct RecordedStep {
    pub pose: Pose,
    /// None at the last step.
    pub action: Option<Action>,
    /// The map tokens, with the frontier cells after this step's update as an agent's grid
    /// has them ([`MapConfig::frontier`]).
    pub tokens: StepTokens,
    /// That frontier's cluster targets, where an explorer sends the robot and asks GLaM.
    pub frontier_targets: Vec<[f32; 2]>,
    /// The expert's walk from this pose, in a recording made with `--relabel`: the pose after
    /// each of its next actions (empty where no walk reaches the goal).
    pub expert: Option<Vec<Pose>>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    pub path: PathBuf,
    pub episode: Episode,
    pub steps: Vec<RecordedStep>,
    pub d_f: usize,
    pub token_size: f32,
    /// The features the recording's map was made with.
    pub features: FeatureSource,
    /// The goal's text feature from the recording's perception (what an agent's memory is
    /// compared with).
    pub goal_feature: Vec<f32>,
}

/// The largest camera side read (a corrupt size would otherwise ask for that much memory).
const MAX_SIDE: u32 = 4096;

/// One camera's messages at one step.
#[derive(Default)]
struct FrameParts {
    calibration: Option<fg::CameraCalibration>,
    depth: Option<fg::RawImage>,
    /// Kept only where the map's features are an encoder's, which reads the colour images.
    rgb: Option<fg::RawImage>,
    semantics: Option<fg::RawImage>,
    camera_to_robot: Option<Isometry3<f32>>,
}

/// The recorder's check of one step: its exact pose and its map's size and digest.
struct Check {
    pose: Pose,
    tokens: usize,
    digest: String,
}

impl Recording {
    pub fn read(path: &Path) -> Result<Self, DataError> {
        let bytes = std::fs::read(path).map_err(|e| DataError::file(path, e))?;
        let topic_err = |topic: &str, reason: String| DataError::Topic {
            path: path.to_path_buf(),
            topic: topic.to_string(),
            reason,
        };
        let mut episode = None;
        let mut map = None;
        let mut poses = BTreeMap::new();
        let mut actions = BTreeMap::new();
        let mut checks = BTreeMap::new();
        let mut walks = BTreeMap::new();
        let mut frames: BTreeMap<(usize, String), FrameParts> = BTreeMap::new();
        super::framing::check(&bytes)
            .map_err(|e| DataError::file(path, format!("corrupt or truncated: {e}")))?;
        let stream = mcap::MessageStream::new(&bytes).map_err(|e| DataError::file(path, e))?;
        for m in stream {
            let m = m.map_err(|e| DataError::file(path, format!("corrupt or truncated: {e}")))?;
            let topic = m.channel.topic.as_str();
            let step = (m.log_time / STEP_NS) as usize;
            let err = |reason: String| topic_err(topic, format!("step {step}: {reason}"));
            let json = || serde_json::from_slice::<Value>(&m.data).map_err(|e| err(e.to_string()));
            let camera = topic
                .strip_prefix("/camera/")
                .and_then(|t| t.split_once('/'));
            match (topic, camera) {
                (topics::EPISODE, _) => {
                    episode = Some(
                        serde_json::from_value::<Episode>(json()?)
                            .map_err(|e| err(e.to_string()))?,
                    )
                }
                (topics::MAP_CONFIG, _) => {
                    let c = serde_json::from_value::<MapConfig>(json()?)
                        .map_err(|e| err(e.to_string()))?;
                    map = Some(checked_config(c).map_err(err)?);
                }
                (topics::POSE, _) => {
                    let p = fg::PoseInFrame::decode(&*m.data).map_err(|e| err(e.to_string()))?;
                    poses.insert(step, pose_of(&p).map_err(err)?);
                }
                (topics::TF, _) => {
                    let t = fg::FrameTransform::decode(&*m.data).map_err(|e| err(e.to_string()))?;
                    if let Some(view) = t.child_frame_id.strip_prefix("camera_") {
                        let iso = isometry(&t).map_err(err)?;
                        frames
                            .entry((step, view.to_string()))
                            .or_default()
                            .camera_to_robot = Some(iso);
                    }
                }
                (topics::ACTION, _) => {
                    let a = serde_json::from_value::<Action>(json()?["action"].clone())
                        .map_err(|e| err(e.to_string()))?;
                    actions.insert(step, a);
                }
                (topics::MAP_CHECK, _) => {
                    let v = json()?;
                    let num = |i: usize| {
                        v["pose"][i]
                            .as_f64()
                            .map(|x| x as f32)
                            .filter(|x| x.is_finite())
                            .ok_or_else(|| err(format!("pose[{i}] is not a finite f32")))
                    };
                    let check = Check {
                        pose: Pose {
                            x: num(0)?,
                            y: num(1)?,
                            yaw: num(2)?,
                        },
                        tokens: v["tokens"]
                            .as_u64()
                            .ok_or_else(|| err("no token count".into()))?
                            as usize,
                        digest: v["digest"]
                            .as_str()
                            .ok_or_else(|| err("no digest".into()))?
                            .to_string(),
                    };
                    checks.insert(step, check);
                }
                (topics::EXPERT_WALK, _) => {
                    let v = json()?;
                    let poses = v["poses"]
                        .as_array()
                        .ok_or_else(|| err("no poses".into()))?
                        .iter()
                        .enumerate()
                        .map(|(k, p)| {
                            let num = |i: usize| {
                                p[i].as_f64()
                                    .map(|x| x as f32)
                                    .filter(|x| x.is_finite())
                                    .ok_or_else(|| {
                                        err(format!("poses[{k}][{i}] is not a finite f32"))
                                    })
                            };
                            Ok(Pose {
                                x: num(0)?,
                                y: num(1)?,
                                yaw: num(2)?,
                            })
                        })
                        .collect::<Result<Vec<_>, DataError>>()?;
                    walks.insert(step, poses);
                }
                (_, Some((view, kind @ ("depth" | "semantics" | "calibration" | "rgb")))) => {
                    let encoder = map
                        .as_ref()
                        .is_some_and(|m: &MapConfig| m.features != FeatureSource::Synthetic);
                    if kind == "rgb" && !encoder {
                        continue;
                    }
                    let parts = frames.entry((step, view.to_string())).or_default();
                    let image = || fg::RawImage::decode(&*m.data).map_err(|e| err(e.to_string()));
                    match kind {
                        "depth" => parts.depth = Some(image()?),
                        "rgb" => parts.rgb = Some(image()?),
                        "semantics" => parts.semantics = Some(image()?),
                        _ => {
                            parts.calibration = Some(
                                fg::CameraCalibration::decode(&*m.data)
                                    .map_err(|e| err(e.to_string()))?,
                            )
                        }
                    }
                }
                _ => {}
            }
        }
        let episode = episode.ok_or_else(|| topic_err(topics::EPISODE, "missing".into()))?;
        let map = map.ok_or_else(|| topic_err(topics::MAP_CONFIG, "missing".into()))?;
        let n = poses.len();
        if n == 0 {
            return Err(topic_err(topics::POSE, "no steps".into()));
        }
        let scene = Scene::generate(episode.scene_seed, episode.homes);
        let mut perception = map
            .perception(&scene)
            .map_err(|e| topic_err(topics::MAP_CONFIG, e))?;
        let goal_feature = perception
            .service
            .text_feature(&episode.goal)
            .map_err(|e| topic_err(topics::EPISODE, format!("the goal's text feature: {e}")))?;
        let mut memory = map.memory();
        let mut steps = Vec::with_capacity(n);
        let mut visited = Vec::with_capacity(n);
        for s in 0..n {
            let missing = |topic: &str| topic_err(topic, format!("step {s} missing"));
            let pose = *poses.get(&s).ok_or_else(|| missing(topics::POSE))?;
            let action = actions.get(&s).copied();
            if action.is_none() && s + 1 < n {
                return Err(missing(topics::ACTION));
            }
            let check = checks.get(&s).ok_or_else(|| missing(topics::MAP_CHECK))?;
            let frames = map
                .views
                .iter()
                .map(|view| {
                    let parts = frames.remove(&(s, view.clone())).unwrap_or_default();
                    frame(view, parts)
                        .map_err(|(topic, reason)| topic_err(&topic, format!("step {s}: {reason}")))
                })
                .collect::<Result<Vec<_>, _>>()?;
            let obs = Observation {
                step: s as u32,
                pose: check.pose,
                robot_to_world: check.pose.robot_to_world(),
                frames,
                detections: vec![],
                collided: false,
                done: s + 1 == n,
            };
            perception
                .update(&mut memory, &obs, s as u64, &mut Default::default())
                .map_err(|e| {
                    topic_err(
                        topics::MAP_CHECK,
                        format!("step {s}: rebuilding the map: {e}"),
                    )
                })?;
            let mut tokens = map.tokens(&memory);
            let got = digest(&tokens);
            if tokens.centers.len() != check.tokens || got != check.digest {
                return Err(topic_err(
                    topics::MAP_CHECK,
                    format!(
                        "step {s}: the map rebuilt from the recorded frames ({} tokens, digest \
                         {got}) is not the recorded one ({} tokens, digest {})",
                        tokens.centers.len(),
                        check.tokens,
                        check.digest
                    ),
                ));
            }
            visited.push([check.pose.x, check.pose.y]);
            let frontier = map.frontier(&memory, &visited);
            tokens.frontier = frontier.cells;
            steps.push(RecordedStep {
                pose,
                action,
                frontier_targets: frontier.targets,
                tokens,
                expert: walks.remove(&s),
            });
        }
        Ok(Self {
            path: path.to_path_buf(),
            episode,
            steps,
            d_f: map.d_f,
            token_size: map.token_size,
            features: map.features.clone(),
            goal_feature,
        })
    }
}

/// A map config within what a reader can rebuild without running out of memory.
fn checked_config(c: MapConfig) -> Result<MapConfig, String> {
    let within = |x: f32, lo: f32, hi: f32| x.is_finite() && (lo..=hi).contains(&x);
    if !(1..=4096).contains(&c.d_f) {
        return Err(format!("d_f {} is not in 1..=4096", c.d_f));
    }
    for (what, v) in [("voxel_size", c.voxel_size), ("token_size", c.token_size)] {
        if !within(v, 0.01, 10.0) {
            return Err(format!("{what} {v:?} is not in [0.01, 10] m"));
        }
    }
    if !within(c.max_range, 0.0, 100.0) || c.mask_stride == 0 {
        return Err(format!(
            "max_range {:?} is not in [0, 100] m or mask_stride is 0",
            c.max_range
        ));
    }
    if c.views.is_empty() || c.views.len() > 16 {
        return Err(format!("{} views, expected 1 to 16", c.views.len()));
    }
    Ok(c)
}

fn finite(what: &str, v: f64) -> Result<f32, String> {
    Some(v as f32)
        .filter(|x| x.is_finite())
        .ok_or_else(|| format!("{what} {v} is not a finite f32"))
}

/// The robot's pose of a `PoseInFrame` (yaw from the quaternion about z).
fn pose_of(p: &fg::PoseInFrame) -> Result<Pose, String> {
    let pose = p.pose.clone().unwrap_or_default();
    let (t, q) = (
        pose.position.unwrap_or_default(),
        pose.orientation.unwrap_or_default(),
    );
    let (z, w) = (finite("orientation.z", q.z)?, finite("orientation.w", q.w)?);
    Ok(Pose {
        x: finite("position.x", t.x)?,
        y: finite("position.y", t.y)?,
        yaw: 2.0 * z.atan2(w),
    })
}

/// A `FrameTransform` as an isometry; its rotation must be a unit quaternion.
fn isometry(t: &fg::FrameTransform) -> Result<Isometry3<f32>, String> {
    let (v, q) = (
        t.translation.clone().unwrap_or_default(),
        t.rotation.clone().unwrap_or_default(),
    );
    let q = Quaternion::new(
        finite("rotation.w", q.w)?,
        finite("rotation.x", q.x)?,
        finite("rotation.y", q.y)?,
        finite("rotation.z", q.z)?,
    );
    if (q.norm() - 1.0).abs() > 1e-3 {
        return Err(format!(
            "rotation of norm {} is not a unit quaternion",
            q.norm()
        ));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(
            finite("translation.x", v.x)?,
            finite("translation.y", v.y)?,
            finite("translation.z", v.z)?,
        ),
        UnitQuaternion::new_unchecked(q),
    ))
}

/// One camera's frame from its messages; `Err` names the topic at fault.
fn frame(view: &str, p: FrameParts) -> Result<CameraFrame, (String, String)> {
    let at = |kind: &str, reason: String| (topics::camera(view, kind), reason);
    let cal = p
        .calibration
        .ok_or_else(|| at("calibration", "missing".into()))?;
    let bad = |reason: String| at("calibration", reason);
    if cal.k.len() != 9 {
        return Err(bad(format!("K has {} values, expected 9", cal.k.len())));
    }
    let (w, h) = (cal.width, cal.height);
    if !(1..=MAX_SIDE).contains(&w) || !(1..=MAX_SIDE).contains(&h) {
        return Err(bad(format!(
            "{w} x {h} pixels, expected 1 to {MAX_SIDE} a side"
        )));
    }
    let k = |i: usize, what: &str| finite(what, cal.k[i]).map_err(bad);
    let intrinsics = Intrinsics {
        fx: k(0, "fx")?,
        fy: k(4, "fy")?,
        cx: k(2, "cx")?,
        cy: k(5, "cy")?,
        width: w as usize,
        height: h as usize,
    };
    if intrinsics.fx <= 0.0 || intrinsics.fy <= 0.0 {
        return Err(bad("fx and fy must be positive".into()));
    }
    let pixels = (w * h) as usize;
    let image = |kind: &str, img: Option<fg::RawImage>, encoding: &str, bpp: usize| {
        let img = img.ok_or_else(|| at(kind, "missing".into()))?;
        if img.encoding != encoding || (img.width, img.height) != (w, h) {
            return Err(at(
                kind,
                format!(
                    "{} x {} {:?}, expected {w} x {h} {encoding:?} as calibrated",
                    img.width, img.height, img.encoding
                ),
            ));
        }
        if img.data.len() != pixels * bpp {
            return Err(at(
                kind,
                format!("{} bytes, expected {}", img.data.len(), pixels * bpp),
            ));
        }
        Ok(img.data)
    };
    let depth = image("depth", p.depth, "32FC1", 4)?
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let instances = image("semantics", p.semantics, "mono16", 2)?
        .chunks_exact(2)
        .map(|c| semantic_id(u16::from_le_bytes([c[0], c[1]])))
        .collect();
    // Read where an encoder's map needs it (the message loop keeps it only then).
    let rgb = match p.rgb {
        Some(img) => image("rgb", Some(img), "rgb8", 3)?,
        None => vec![],
    };
    Ok(CameraFrame {
        name: view.to_string(),
        intrinsics,
        camera_to_robot: p.camera_to_robot.ok_or_else(|| {
            (
                topics::TF.to_string(),
                format!("no transform base_link -> camera_{view}"),
            )
        })?,
        depth,
        rgb,
        instances: Some(instances),
    })
}
