//! A simulated object detector over a frame's instance image: each object with enough pixels in
//! view is detected unless missed, with its mask and a confidence; a view may also give a false
//! detection (at `false_positive_rate`) of a random category over a patch of wall or floor.
//!
//! In easy homes an object is missed at `miss_rate` and its confidence grows with its size in
//! view. In hard homes the detector behaves as real ones do ([`HardDetector`]): misses grow with
//! distance and shrink with the mask's size, similar categories are confused at the rates of
//! `CONFUSIONS`, confidences of true and confused labels overlap, and an error persists while
//! the object is seen from about the same place.

use crate::robot::{CameraFrame, Pose, ViewDetection};
use crate::tensor::random::SplitMix;

use super::scene::{Object, Scene, FIRST_OBJECT, GOAL_CATEGORIES};
use super::semantics::CONFUSIONS;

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

/// The hard homes' detector model: the probability of a miss is
/// `base_miss + per_metre * (depth - 1) - per_share * share`, clamped to `[min_miss, max_miss]`,
/// with `depth` the median depth of the object's pixels (m) and `share` its fraction of the
/// view; a detected object's label is confused per `CONFUSIONS`; a true label's confidence is
/// `true_confidence + spread * u + 2 share`, a confused one's `confused_confidence + spread * u`
/// (u uniform in [0, 1)), clamped to `[0.05, 0.99]`. False detections come at
/// `false_positive_rate` per view and place, and persist at that place.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HardDetector {
    /// Fewest pixels of an object that can be detected (small objects are seen only near).
    pub min_pixels: usize,
    pub base_miss: f32,
    pub per_metre: f32,
    pub per_share: f32,
    pub min_miss: f32,
    pub max_miss: f32,
    pub true_confidence: f32,
    pub confused_confidence: f32,
    pub spread: f32,
    /// The chance that a view, from a place it has not looked from, shows a false detection.
    pub false_positive_rate: f32,
}

impl Default for HardDetector {
    fn default() -> Self {
        Self {
            min_pixels: 100,
            base_miss: 0.15,
            per_metre: 0.25,
            per_share: 2.0,
            min_miss: 0.03,
            max_miss: 0.9,
            true_confidence: 0.3,
            confused_confidence: 0.3,
            spread: 0.4,
            false_positive_rate: 0.01,
        }
    }
}

/// The detections in `frames`, seen from `pose`.
pub fn detect(
    scene: &Scene,
    pose: &Pose,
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
            if pixels.len() < config.min_pixels {
                continue;
            }
            let share = pixels.len() as f32 / ids.len() as f32;
            let object = &scene.objects[o];
            let (category, confidence) = if scene.homes.is_easy() {
                if rng.unit() < config.miss_rate {
                    continue;
                }
                let c = 0.55 + 2.0 * share + 0.1 * rng.uniform();
                (object.category, c)
            } else {
                let model = HardDetector::default();
                if pixels.len() < model.min_pixels {
                    continue;
                }
                let mut depths: Vec<f32> = pixels.iter().map(|&i| f.depth[i as usize]).collect();
                let mid = depths.len() / 2;
                let depth = *depths.select_nth_unstable_by(mid, f32::total_cmp).1;
                let mut look = viewpoint(scene, object, pose, depth);
                match hard(&model, object.category, depth, share, &mut look) {
                    Some(d) => d,
                    None => continue,
                }
            };
            out.push(ViewDetection {
                view,
                category: category.to_string(),
                confidence: confidence.clamp(0.05, 0.99),
                pixels,
                instance: Some(object.id),
            });
        }
        // In hard homes a false detection, too, persists while the view looks from about the
        // same place (1 m cells, the camera's heading in 45-degree sectors).
        let mut persistent;
        let (rng, rate): (&mut SplitMix, f32) = if scene.homes.is_easy() {
            (&mut *rng, config.false_positive_rate)
        } else {
            let heading = pose.yaw + view as f32 * std::f32::consts::FRAC_PI_2;
            let key = format!(
                "false {} {} {}",
                pose.x.floor() as i64,
                pose.y.floor() as i64,
                (heading / std::f32::consts::FRAC_PI_4).floor() as i64
            );
            persistent = SplitMix::named(scene.seed, &key);
            (&mut persistent, HardDetector::default().false_positive_rate)
        };
        if rng.unit() < rate {
            let (w, h) = (f.intrinsics.width, f.intrinsics.height);
            let (bw, bh) = ((w / 8).max(1), (h / 8).max(1));
            let (x0, y0) = (rng.below(w - bw + 1), rng.below(h - bh + 1));
            let pixels: Vec<u32> = (y0..y0 + bh)
                .flat_map(|y| (x0..x0 + bw).map(move |x| (y * w + x) as u32))
                .filter(|&i| scene.object(ids[i as usize]).is_none() && f.depth[i as usize] > 0.0)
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

/// A detector's errors depend on what it sees, not on the frame: the same object from about
/// the same place (bearing in 45-degree sectors, depth in whole metres) gets the same draws,
/// so a miss or a confusion persists until the robot looks from elsewhere.
fn viewpoint(scene: &Scene, object: &Object, pose: &Pose, depth: f32) -> SplitMix {
    let c = object.bounds.centre();
    let bearing = (c[1] - pose.y).atan2(c[0] - pose.x);
    let sector = (bearing / std::f32::consts::FRAC_PI_4).floor() as i64;
    let key = format!("{} {} {}", object.id, sector, depth.floor() as i64);
    SplitMix::named(scene.seed, &key)
}

/// One object in view under the hard-home model: its reported category and confidence, or
/// None for a miss.
fn hard(
    m: &HardDetector,
    category: &'static str,
    depth: f32,
    share: f32,
    rng: &mut SplitMix,
) -> Option<(&'static str, f32)> {
    let miss = (m.base_miss + m.per_metre * (depth - 1.0) - m.per_share * share)
        .clamp(m.min_miss, m.max_miss);
    if rng.unit() < miss {
        return None;
    }
    let mut draw = rng.unit();
    for &(from, to, rate) in &CONFUSIONS {
        if from == category {
            if draw < rate {
                return Some((to, m.confused_confidence + m.spread * rng.unit()));
            }
            draw -= rate;
        }
    }
    Some((
        category,
        m.true_confidence + m.spread * rng.unit() + 2.0 * share,
    ))
}
