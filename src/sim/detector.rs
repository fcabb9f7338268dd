//! A simulated object detector over a frame's instance image: each object with enough pixels in
//! view is detected unless missed (at `miss_rate`), with its mask and a confidence that grows
//! with its size in view; a view may also give a false detection (at `false_positive_rate`) of a
//! random category over a patch of wall or floor.

use crate::memory::CameraFrame;
use crate::tensor::random::SplitMix;

use super::scene::{Scene, FIRST_OBJECT, GOAL_CATEGORIES};

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DetectorConfig {
    pub miss_rate: f32,
    pub false_positive_rate: f32,
    /// Fewest pixels of an object that can be detected.
    pub min_pixels: usize,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            miss_rate: 0.1,
            false_positive_rate: 0.02,
            min_pixels: 20,
        }
    }
}

/// One detection in one view.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewDetection {
    pub view: usize,
    pub category: String,
    /// Row-major pixel indices of the mask.
    pub pixels: Vec<u32>,
    pub confidence: f32,
    /// The object it is of (None for a false detection); for evaluation, not for agents.
    pub instance: Option<u32>,
}

pub fn detect(
    scene: &Scene,
    frames: &[CameraFrame],
    config: &DetectorConfig,
    rng: &mut SplitMix,
) -> Vec<ViewDetection> {
    let mut out = vec![];
    for (view, f) in frames.iter().enumerate() {
        let Some(ids) = &f.instances else { continue };
        let mut masks: Vec<Vec<u32>> = vec![vec![]; scene.objects.len()];
        for (i, &id) in ids.iter().enumerate() {
            if let Some(o) = id.checked_sub(FIRST_OBJECT) {
                if let Some(m) = masks.get_mut(o as usize) {
                    m.push(i as u32);
                }
            }
        }
        for (o, pixels) in masks.into_iter().enumerate() {
            if pixels.len() < config.min_pixels || rng.unit() < config.miss_rate {
                continue;
            }
            let share = pixels.len() as f32 / ids.len() as f32;
            out.push(ViewDetection {
                view,
                category: scene.objects[o].category.to_string(),
                confidence: (0.55 + 2.0 * share + 0.1 * rng.uniform()).clamp(0.05, 0.99),
                pixels,
                instance: Some(scene.objects[o].id),
            });
        }
        if rng.unit() < config.false_positive_rate {
            let (w, h) = (f.intrinsics.width, f.intrinsics.height);
            let (bw, bh) = ((w / 8).max(1), (h / 8).max(1));
            let (x0, y0) = (rng.below(w - bw + 1), rng.below(h - bh + 1));
            let pixels: Vec<u32> = (y0..y0 + bh)
                .flat_map(|y| (x0..x0 + bw).map(move |x| (y * w + x) as u32))
                .filter(|&i| ids[i as usize] < FIRST_OBJECT && f.depth[i as usize] > 0.0)
                .collect();
            if !pixels.is_empty() {
                out.push(ViewDetection {
                    view,
                    category: GOAL_CATEGORIES[rng.below(GOAL_CATEGORIES.len())].to_string(),
                    pixels,
                    confidence: rng.range(0.3, 0.6),
                    instance: None,
                });
            }
        }
    }
    out
}
