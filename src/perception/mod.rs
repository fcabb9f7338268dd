//! Perception: each frame's features from the feature service, the depth views back-projected
//! with them (`camera.rs`), and the detector's masks into landmark detections (world points and
//! the mean feature under the mask), handed to what fuses them: the memory, the next stage,
//! through [`Fuse`].

mod camera;
mod detection;

use std::time::Instant;

use crate::robot::{FeatureError, FeatureService, Observation};

pub(crate) use camera::Row;
pub use camera::{back_project, Cloud, DepthView, Features, ViewError};
pub use detection::Detection;

/// What takes an observation's views and detections once perceived (the memory).
pub trait Fuse {
    type Error: From<FeatureError>;

    fn fuse(
        &mut self,
        views: &[DepthView],
        detections: &[Detection],
        robot_to_world: &nalgebra::Isometry3<f32>,
        step: u64,
        max_range: f32,
    ) -> Result<(), Self::Error>;
}

/// Wall time an agent spent, by part (ms, summed over the steps so far): perception fills the
/// first two.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Timings {
    pub features_ms: f64,
    pub memory_ms: f64,
    pub predictor_ms: f64,
    pub planner_ms: f64,
}

pub struct Perception {
    pub service: Box<dyn FeatureService + Send>,
    pub max_range: f32,
    /// Every how many mask pixels one is back-projected for a detection.
    pub mask_stride: usize,
}

impl Perception {
    /// Updates `memory` with `obs` at `step`; returns this observation's detections as the memory
    /// took them.
    pub fn update<M: Fuse>(
        &mut self,
        memory: &mut M,
        obs: &Observation,
        step: u64,
        timings: &mut Timings,
    ) -> Result<Vec<Detection>, M::Error> {
        self.update_with(memory, obs, step, timings, |_| {})
    }

    /// [`Self::update`], showing `on_views` the observation's views (with their features) as
    /// they are fused.
    pub fn update_with<M: Fuse>(
        &mut self,
        memory: &mut M,
        obs: &Observation,
        step: u64,
        timings: &mut Timings,
        on_views: impl FnOnce(&[DepthView]),
    ) -> Result<Vec<Detection>, M::Error> {
        let t = Instant::now();
        let features = self.service.frames_features(&obs.frames)?;
        timings.features_ms += t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let views: Vec<_> = obs
            .frames
            .iter()
            .zip(&features)
            .map(|(f, feat)| DepthView::of(f, feat))
            .collect();
        let d = self.service.d_f();
        let mut detections = vec![];
        for det in &obs.detections {
            let Some(view) = views.get(det.view) else {
                continue;
            };
            let w = view.intrinsics.width;
            let mut points = vec![];
            let mut feature = vec![0.0f32; d];
            for &i in det.pixels.iter().step_by(self.mask_stride.max(1)) {
                let (u, v) = (i as usize % w, i as usize / w);
                if let Some(p) = view.pixel_point(u, v, &obs.robot_to_world, self.max_range) {
                    points.push(p);
                    feature
                        .iter_mut()
                        .zip(view.feature(u, v, d))
                        .for_each(|(a, b)| *a += b);
                }
            }
            if points.is_empty() {
                continue;
            }
            let n = points.len() as f32;
            feature.iter_mut().for_each(|f| *f /= n);
            detections.push(Detection {
                category: det.category.clone(),
                points,
                feature,
                confidence: det.confidence,
            });
        }
        on_views(&views);
        memory.fuse(
            &views,
            &detections,
            &obs.robot_to_world,
            step,
            self.max_range,
        )?;
        timings.memory_ms += t.elapsed().as_secs_f64() * 1e3;
        Ok(detections)
    }
}
