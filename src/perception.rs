//! Perception: each frame's features from the feature service, the frames fused into the
//! memory, and the detector's masks back-projected into landmark detections (world points and
//! the mean feature under the mask).

use std::time::Instant;

use crate::memory::{DepthView, Detection, Memory, MemoryError};
use crate::robot::{FeatureService, Observation};

use crate::nav::Timings;

pub struct Perception {
    pub service: Box<dyn FeatureService + Send>,
    pub max_range: f32,
    /// Every how many mask pixels one is back-projected for a detection.
    pub mask_stride: usize,
}

impl Perception {
    /// Updates `memory` with `obs` at `step`; returns this observation's detections as the memory
    /// took them.
    pub fn update(
        &mut self,
        memory: &mut Memory,
        obs: &Observation,
        step: u64,
        timings: &mut Timings,
    ) -> Result<Vec<Detection>, MemoryError> {
        self.update_with(memory, obs, step, timings, |_| {})
    }

    /// [`Self::update`], showing `on_views` the observation's views (with their features) as
    /// they are fused.
    pub fn update_with(
        &mut self,
        memory: &mut Memory,
        obs: &Observation,
        step: u64,
        timings: &mut Timings,
        on_views: impl FnOnce(&[DepthView]),
    ) -> Result<Vec<Detection>, MemoryError> {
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
        memory.observe(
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
