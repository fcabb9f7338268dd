//! The feature service: per-pixel visual features of a camera frame, and a goal text's feature in
//! the same space. A deployment plugs in its frozen visual-language encoder; the simulator
//! provides a synthetic one.

use super::CameraFrame;

/// A feature service's input or output that is not as expected.
#[derive(Debug, thiserror::Error)]
pub enum FeatureError {
    #[error("view '{view}': {reason}")]
    View { view: String, reason: String },
    #[error("{0}")]
    Input(String),
}

/// A view's features as a service returns them: `[ceil(height / stride), ceil(width / stride),
/// D_f]`, pixel (u, v) having the feature of cell (u / stride, v / stride).
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureMap {
    pub stride: usize,
    pub d_f: usize,
    pub data: Vec<f32>,
}

/// Gives visual features of frames and text features of goals, in one space of `d_f` dims.
pub trait FeatureService {
    fn d_f(&self) -> usize;
    /// Per-pixel features of one frame.
    fn frame_features(&mut self, frame: &CameraFrame) -> Result<FeatureMap, FeatureError>;
    /// The features of one observation's frames, in their order: one call, so that a service
    /// can run them as one batch (an encoder).
    fn frames_features(&mut self, frames: &[CameraFrame]) -> Result<Vec<FeatureMap>, FeatureError> {
        frames.iter().map(|f| self.frame_features(f)).collect()
    }
    /// The feature of a goal description, comparable by cosine with frame features.
    fn text_feature(&mut self, text: &str) -> Result<Vec<f32>, FeatureError>;
}

/// Features computed outside the engine (a deployment's encoder, an external simulator) and
/// handed in with each observation: the frames' feature maps in the order the frames come, and
/// the goal's text feature. A [`ProvidedFeatures`] is a handle: the agent owns one clone as its
/// service, the caller keeps another to hand features in.
#[derive(Clone)]
pub struct ProvidedFeatures {
    d_f: usize,
    inner: std::sync::Arc<std::sync::Mutex<Provided>>,
}

#[derive(Default)]
struct Provided {
    frames: std::collections::VecDeque<FeatureMap>,
    goal: Option<Vec<f32>>,
}

impl ProvidedFeatures {
    pub fn new(d_f: usize) -> Self {
        Self {
            d_f,
            inner: Default::default(),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Provided> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The next observation's feature maps, one per frame in frame order.
    pub fn give_frames(&self, maps: Vec<FeatureMap>) -> Result<(), FeatureError> {
        if let Some(m) = maps.iter().find(|m| m.d_f != self.d_f) {
            return Err(FeatureError::Input(format!(
                "features: D_f {}, expected {}",
                m.d_f, self.d_f
            )));
        }
        let mut p = self.lock();
        p.frames.clear();
        p.frames.extend(maps);
        Ok(())
    }

    /// The goal's text feature (for the next reset).
    pub fn give_goal(&self, feature: Vec<f32>) -> Result<(), FeatureError> {
        if feature.len() != self.d_f {
            return Err(FeatureError::Input(format!(
                "goal_feature: {} values, expected D_f = {}",
                feature.len(),
                self.d_f
            )));
        }
        self.lock().goal = Some(feature);
        Ok(())
    }
}

impl FeatureService for ProvidedFeatures {
    fn d_f(&self) -> usize {
        self.d_f
    }

    fn frame_features(&mut self, frame: &CameraFrame) -> Result<FeatureMap, FeatureError> {
        let map = self
            .lock()
            .frames
            .pop_front()
            .ok_or_else(|| FeatureError::View {
                view: frame.name.clone(),
                reason: "no features were given for this frame".into(),
            })?;
        let k = &frame.intrinsics;
        let cells = k.height.div_ceil(map.stride.max(1)) * k.width.div_ceil(map.stride.max(1));
        if map.stride == 0 || map.data.len() != cells * self.d_f {
            return Err(FeatureError::View {
                view: frame.name.clone(),
                reason: format!(
                    "features hold {} values, expected {cells} cells of stride {} x D_f {} for \
                     {}x{} pixels",
                    map.data.len(),
                    map.stride,
                    self.d_f,
                    k.width,
                    k.height
                ),
            });
        }
        Ok(map)
    }

    fn text_feature(&mut self, text: &str) -> Result<Vec<f32>, FeatureError> {
        self.lock()
            .goal
            .clone()
            .ok_or_else(|| FeatureError::Input(format!("goal {text:?}: no goal feature was given")))
    }
}
