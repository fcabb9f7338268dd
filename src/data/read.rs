//! Reading a recording back: the episode, and per step the robot pose, the action and the map
//! tokens, checked to be complete. A truncated or corrupt file is an error naming the file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use base64::Engine;
use serde_json::Value;

use crate::memory::StepTokens;
use crate::sim::{Action, Episode, Pose};

use super::topics::{self, STEP_NS};
use super::DataError;

#[derive(Clone, Debug, PartialEq)]
pub struct RecordedStep {
    pub pose: Pose,
    /// None at the last step.
    pub action: Option<Action>,
    pub tokens: StepTokens,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    pub path: PathBuf,
    pub episode: Episode,
    pub steps: Vec<RecordedStep>,
    pub d_f: usize,
    pub token_size: f32,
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
        let mut poses = BTreeMap::new();
        let mut actions = BTreeMap::new();
        let mut tokens = BTreeMap::new();
        let (mut d_f, mut token_size) = (None, None);
        super::framing::check(&bytes)
            .map_err(|e| DataError::file(path, format!("corrupt or truncated: {e}")))?;
        let stream = mcap::MessageStream::new(&bytes).map_err(|e| DataError::file(path, e))?;
        for m in stream {
            let m = m.map_err(|e| DataError::file(path, format!("corrupt or truncated: {e}")))?;
            let topic = m.channel.topic.as_str();
            if ![
                topics::EPISODE,
                topics::POSE,
                topics::ACTION,
                topics::TOKENS,
            ]
            .contains(&topic)
            {
                continue;
            }
            let v: Value =
                serde_json::from_slice(&m.data).map_err(|e| topic_err(topic, e.to_string()))?;
            let step = (m.log_time / STEP_NS) as usize;
            // A number beyond f32's range would turn into an infinity here.
            let num = |v: &Value, what: &str| {
                v.as_f64()
                    .map(|x| x as f32)
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| topic_err(topic, format!("{what} is not a finite f32 number")))
            };
            match topic {
                topics::EPISODE => {
                    episode = Some(
                        serde_json::from_value::<Episode>(v)
                            .map_err(|e| topic_err(topic, e.to_string()))?,
                    )
                }
                topics::POSE => {
                    let p = &v["pose"];
                    let (z, w) = (
                        num(&p["orientation"]["z"], "orientation.z")?,
                        num(&p["orientation"]["w"], "orientation.w")?,
                    );
                    poses.insert(
                        step,
                        Pose {
                            x: num(&p["position"]["x"], "position.x")?,
                            y: num(&p["position"]["y"], "position.y")?,
                            yaw: 2.0 * z.atan2(w),
                        },
                    );
                }
                topics::ACTION => {
                    let a = serde_json::from_value::<Action>(v["action"].clone())
                        .map_err(|e| topic_err(topic, e.to_string()))?;
                    actions.insert(step, a);
                }
                _ => {
                    let stride = v["point_stride"]
                        .as_u64()
                        .ok_or_else(|| topic_err(topic, "no point_stride".into()))?
                        as usize;
                    if stride < 12 || !stride.is_multiple_of(4) {
                        return Err(topic_err(
                            topic,
                            format!("point_stride {stride} is not 4 * (3 + D_f)"),
                        ));
                    }
                    let d = stride / 4 - 3;
                    // Every step's tokens are read with one width and one size.
                    if d_f.is_some_and(|e| e != d) {
                        return Err(topic_err(
                            topic,
                            format!(
                                "step {step}: point_stride {stride} (D_f {d}), earlier steps have D_f {}",
                                d_f.unwrap_or_default()
                            ),
                        ));
                    }
                    let size = num(&v["token_size"], "token_size")?;
                    if size <= 0.0 || token_size.is_some_and(|e| e != size) {
                        return Err(topic_err(
                            topic,
                            format!(
                                "step {step}: token_size {size:?}, expected one positive size for every step"
                            ),
                        ));
                    }
                    let data = base64::engine::general_purpose::STANDARD
                        .decode(v["data"].as_str().unwrap_or_default())
                        .map_err(|e| topic_err(topic, e.to_string()))?;
                    if data.len() % stride != 0 {
                        return Err(topic_err(
                            topic,
                            format!("{} bytes are not whole points of {stride}", data.len()),
                        ));
                    }
                    let floats: Vec<f32> = data
                        .chunks_exact(4)
                        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                        .collect();
                    if let Some(i) = floats.iter().position(|x| !x.is_finite()) {
                        return Err(topic_err(
                            topic,
                            format!(
                                "step {step}: non-finite value at flat index {i} of its points"
                            ),
                        ));
                    }
                    let mut t = StepTokens::default();
                    for p in floats.chunks_exact(3 + d) {
                        t.centers.push([p[0], p[1], p[2]]);
                        t.features.extend_from_slice(&p[3..]);
                    }
                    d_f = Some(d);
                    token_size = Some(size);
                    tokens.insert(step, t);
                }
            }
        }
        let episode = episode.ok_or_else(|| topic_err(topics::EPISODE, "missing".into()))?;
        let n = poses.len();
        if n == 0 {
            return Err(topic_err(topics::POSE, "no steps".into()));
        }
        let mut steps = Vec::with_capacity(n);
        for s in 0..n {
            let pose = *poses
                .get(&s)
                .ok_or_else(|| topic_err(topics::POSE, format!("step {s} missing")))?;
            let t = tokens
                .remove(&s)
                .ok_or_else(|| topic_err(topics::TOKENS, format!("step {s} missing")))?;
            let action = actions.get(&s).copied();
            if action.is_none() && s + 1 < n {
                return Err(topic_err(topics::ACTION, format!("step {s} missing")));
            }
            steps.push(RecordedStep {
                pose,
                action,
                tokens: t,
            });
        }
        Ok(Self {
            path: path.to_path_buf(),
            episode,
            steps,
            d_f: d_f.unwrap_or(0),
            token_size: token_size.unwrap_or(0.1),
        })
    }
}
