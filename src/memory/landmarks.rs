//! Object instances from detections: each detection is added as a new landmark or fused into a
//! matching one (same category, and the detection's box touching the landmark's or its
//! centroid near enough); landmarks that should have been visible
//! but were not seen lose confidence and are dropped after repeated misses, so a moved object
//! does not stay forever.

use std::collections::BTreeMap;

use crate::perception::Detection;

/// The cell size (m) of a landmark's surface points.
pub const SURFACE_CELL: f32 = 0.05;

/// The gap (m) within which a detection's box touches a landmark's.
/// One view of a sofa sees one side of it and the next another, with centroids a metre apart:
/// by the centroids alone each made a landmark of its own, whose evidence started over.
pub const TOUCH_GAP: f32 = 0.1;

/// Whether a detection's or landmark's category names the goal: equal ignoring case, so that
/// "Chair" from one detector matches the goal "chair".
pub fn same_category(a: &str, b: &str) -> bool {
    // Compared char by char, lowercased as they come: it runs per landmark and detection at
    // every step, and needs no lowercased copies.
    a == b
        || a.chars()
            .flat_map(char::to_lowercase)
            .eq(b.chars().flat_map(char::to_lowercase))
}

/// An object instance in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Landmark {
    pub id: u64,
    pub category: String,
    pub centroid: [f32; 3],
    /// Axis-aligned bounds `[min, max]` of every point seen.
    pub extent: [[f32; 3]; 2],
    /// Points seen on it, in the floor plane: the first in each 5 cm cell. Each is a point of
    /// the object, so the object is no farther than the nearest of them; its box (the extent)
    /// can be, when it holds space the object does not (two instances fused, a shape seen from
    /// one side).
    pub surface: BTreeMap<[i32; 2], [f32; 2]>,
    pub feature: Vec<f32>,
    pub confidence: f32,
    pub observations: u32,
    pub first_seen: u64,
    pub last_seen: u64,
    /// Consecutive observations in which it should have been visible but was not detected.
    pub missed: u32,
}

/// What one observation did to the landmark memory.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LandmarkUpdate {
    pub added: Vec<u64>,
    pub fused: Vec<u64>,
    pub dropped: Vec<u64>,
}

/// The landmark memory and its policy.
#[derive(Clone, Debug, PartialEq)]
pub struct LandmarkMemory {
    pub landmarks: Vec<Landmark>,
    /// Largest centroid distance (m) at which a detection fuses into a landmark.
    pub merge_distance: f32,
    /// Confidence is multiplied by this at each miss.
    pub miss_decay: f32,
    /// Misses in a row after which a landmark is dropped.
    pub miss_limit: u32,
    pub(crate) next_id: u64,
}

fn add_surface(surface: &mut BTreeMap<[i32; 2], [f32; 2]>, points: &[[f32; 3]]) {
    for p in points {
        let key = [p[0], p[1]].map(|v| (v / SURFACE_CELL).floor() as i32);
        surface.entry(key).or_insert([p[0], p[1]]);
    }
}

impl Landmark {
    /// Distance in the floor plane from (x, y) to the nearest point seen on it.
    pub fn surface_distance(&self, x: f32, y: f32) -> f32 {
        self.nearest_surface(x, y)
            .map_or(f32::INFINITY, |p| (p[0] - x).hypot(p[1] - y))
    }

    /// Distance in the floor plane from (x, y) to its extent: no more than the distance to the
    /// nearest point seen on it, since every point seen is inside the extent.
    pub fn extent_distance(&self, x: f32, y: f32) -> f32 {
        let [lo, hi] = self.extent;
        let dx = (lo[0] - x).max(x - hi[0]).max(0.0);
        let dy = (lo[1] - y).max(y - hi[1]).max(0.0);
        dx.hypot(dy)
    }

    /// The share of `points` within a surface cell of a point seen on it in the floor plane,
    /// and inside its height less a surface cell at each end (a quarter of it, for a thin
    /// one): a tv's stand under it lies over its floor-plane surface, its top at the tv's
    /// bottom, but is another object. Points are sampled, at most 64 of them, since this runs
    /// per detection and step.
    pub fn covers(&self, points: &[[f32; 3]]) -> f32 {
        let stride = points.len().div_ceil(64).max(1);
        let [lo, hi] = [self.extent[0][2], self.extent[1][2]];
        let inset = SURFACE_CELL.min(0.25 * (hi - lo));
        let [lo, hi] = [lo + inset, hi - inset];
        let (mut near, mut n) = (0usize, 0usize);
        for p in points.iter().step_by(stride) {
            let [x, y] = [p[0], p[1]].map(|v| (v / SURFACE_CELL).floor() as i32);
            n += 1;
            let hit = (lo..=hi).contains(&p[2])
                && (-1..=1)
                    .any(|dx| (-1..=1).any(|dy| self.surface.contains_key(&[x + dx, y + dy])));
            near += usize::from(hit);
        }
        if n == 0 {
            0.0
        } else {
            near as f32 / n as f32
        }
    }

    /// The nearest point seen on it, in the floor plane, from (x, y).
    pub fn nearest_surface(&self, x: f32, y: f32) -> Option<[f32; 2]> {
        self.surface
            .values()
            .min_by(|a, b| {
                (a[0] - x)
                    .hypot(a[1] - y)
                    .total_cmp(&(b[0] - x).hypot(b[1] - y))
            })
            .copied()
    }
}

/// The gap (m) between two boxes `[min, max]`: 0 where they overlap. In height too: a
/// detection beside a tv, touching its footprint but not its height, fused into it, and the
/// agent stopped 0.9 m from it, outside the tv's success places (easy val-0-0).
fn box_gap(a: [[f32; 3]; 2], b: [[f32; 3]; 2]) -> f32 {
    let gap = |i: usize| (a[0][i] - b[1][i]).max(b[0][i] - a[1][i]).max(0.0);
    gap(0).hypot(gap(1)).hypot(gap(2))
}

fn distance(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

impl LandmarkMemory {
    pub fn new(merge_distance: f32, miss_decay: f32, miss_limit: u32) -> Self {
        Self {
            landmarks: Vec::new(),
            merge_distance,
            miss_decay,
            miss_limit,
            next_id: 0,
        }
    }

    pub fn get(&self, id: u64) -> Option<&Landmark> {
        self.landmarks.iter().find(|l| l.id == id)
    }

    /// Takes one observation's detections at `step`. `visible(centroid)` says whether a
    /// landmark should have been seen in this observation (in a view's frustum, not occluded).
    /// Detections without points are ignored.
    pub fn observe(
        &mut self,
        detections: &[Detection],
        visible: impl Fn([f32; 3]) -> bool,
        step: u64,
    ) -> LandmarkUpdate {
        let mut update = LandmarkUpdate::default();
        let mut seen = Vec::new();
        for d in detections {
            let Some(centroid) = d.centroid() else {
                continue;
            };
            let mut ext = [[f32::INFINITY; 3], [f32::NEG_INFINITY; 3]];
            for p in &d.points {
                for i in 0..3 {
                    ext[0][i] = ext[0][i].min(p[i]);
                    ext[1][i] = ext[1][i].max(p[i]);
                }
            }
            // The nearest box among those touching, then the nearest centroid.
            let near = |l: &Landmark| (box_gap(l.extent, ext), distance(l.centroid, centroid));
            let best = self
                .landmarks
                .iter_mut()
                .filter(|l| {
                    let (gap, apart) = near(l);
                    l.category == d.category && (gap <= TOUCH_GAP || apart <= self.merge_distance)
                })
                .min_by(|a, b| {
                    let (a, b) = (near(a), near(b));
                    a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1))
                });
            match best {
                Some(l) => {
                    let n = l.observations as f32;
                    for i in 0..3 {
                        l.centroid[i] = (l.centroid[i] * n + centroid[i]) / (n + 1.0);
                        l.extent[0][i] = l.extent[0][i].min(ext[0][i]);
                        l.extent[1][i] = l.extent[1][i].max(ext[1][i]);
                    }
                    add_surface(&mut l.surface, &d.points);
                    l.feature
                        .iter_mut()
                        .zip(&d.feature)
                        .for_each(|(a, b)| *a = (*a * n + b) / (n + 1.0));
                    l.confidence = 1.0 - (1.0 - l.confidence) * (1.0 - d.confidence);
                    l.observations += 1;
                    l.last_seen = step;
                    l.missed = 0;
                    seen.push(l.id);
                    update.fused.push(l.id);
                }
                None => {
                    let id = self.next_id;
                    self.next_id += 1;
                    let mut surface = BTreeMap::new();
                    add_surface(&mut surface, &d.points);
                    self.landmarks.push(Landmark {
                        id,
                        category: d.category.clone(),
                        centroid,
                        extent: ext,
                        surface,
                        feature: d.feature.clone(),
                        confidence: d.confidence,
                        observations: 1,
                        first_seen: step,
                        last_seen: step,
                        missed: 0,
                    });
                    seen.push(id);
                    update.added.push(id);
                }
            }
        }
        for l in &mut self.landmarks {
            if !seen.contains(&l.id) && visible(l.centroid) {
                l.missed += 1;
                l.confidence *= self.miss_decay;
            }
        }
        let limit = self.miss_limit;
        update.dropped = self
            .landmarks
            .iter()
            .filter(|l| l.missed >= limit)
            .map(|l| l.id)
            .collect();
        self.landmarks.retain(|l| l.missed < limit);
        update
    }
}

#[cfg(test)]
mod tests {
    use super::{same_category, Detection, LandmarkMemory};

    #[test]
    fn a_landmark_covers_points_within_a_surface_cell_of_its_own() {
        // A screen along x, from 0.5 m to 1.1 m high.
        let line: Vec<[f32; 3]> = (0..20)
            .map(|i| [1.0 + 0.05 * i as f32, 2.0, 0.5 + 0.6 * (i % 2) as f32])
            .collect();
        let mut m = LandmarkMemory::new(0.75, 0.8, 8);
        let d = Detection {
            category: "sofa".into(),
            points: line.clone(),
            feature: vec![],
            confidence: 0.9,
        };
        m.observe(&[d], |_| false, 1);
        let l = &m.landmarks[0];
        let shifted = |dy: f32, z: f32| -> Vec<[f32; 3]> {
            line.iter().map(|p| [p[0], p[1] + dy, z]).collect()
        };
        assert_eq!(l.covers(&shifted(0.03, 0.8)), 1.0);
        assert_eq!(l.covers(&shifted(1.0, 0.8)), 0.0);
        let half: Vec<[f32; 3]> = shifted(0.0, 0.8)
            .into_iter()
            .chain(shifted(-1.0, 0.8))
            .collect();
        assert_eq!(l.covers(&half), 0.5);
        assert_eq!(l.covers(&[]), 0.0);
        // Over it in the floor plane but below it, or at its bottom: its stand's top.
        assert_eq!(l.covers(&shifted(0.0, 0.2)), 0.0);
        assert_eq!(l.covers(&shifted(0.0, 0.5)), 0.0);
        assert_eq!(l.covers(&shifted(0.0, 0.56)), 1.0);
    }

    #[test]
    fn one_objects_detections_from_several_views_make_one_landmark() {
        // A 2 m sofa: its front seen from the left end, then from the right end, then its
        // side: centroids up to 1.4 m apart, each view's points over none of the others'.
        let face = |x0: f32, x1: f32| -> Vec<[f32; 3]> {
            (0..20)
                .map(|i| [x0 + (x1 - x0) * i as f32 / 19.0, 1.0, 0.4])
                .collect()
        };
        let side: Vec<[f32; 3]> = (0..20)
            .map(|i| [3.0, 1.0 + 0.045 * i as f32, 0.4])
            .collect();
        let sofa = |points: Vec<[f32; 3]>| Detection {
            category: "sofa".into(),
            points,
            feature: vec![1.0],
            confidence: 0.6,
        };
        let mut m = LandmarkMemory::new(0.5, 0.8, 8);
        m.observe(&[sofa(face(1.0, 1.9))], |_| false, 1);
        m.observe(&[sofa(face(1.95, 3.0))], |_| false, 2);
        let u = m.observe(&[sofa(side)], |_| false, 3);
        assert_eq!(m.landmarks.len(), 1, "{:?}", m.landmarks);
        assert_eq!((u.added.len(), u.fused.len()), (0, 1));
        let l = &m.landmarks[0];
        assert_eq!(l.observations, 3);
        assert_eq!(l.extent[0][0], 1.0);
        assert_eq!(l.extent[1], [3.0, 1.0 + 0.045 * 19.0, 0.4]);
        // A sofa 0.3 m beyond it (past the touching gap) is an object of its own, and so is a
        // chair against it.
        m.observe(&[sofa(face(3.3, 4.0))], |_| false, 4);
        let chair = Detection {
            category: "chair".into(),
            ..sofa(face(1.0, 1.5))
        };
        m.observe(&[chair], |_| false, 5);
        // And a false detection on the floor in front of it: its footprint over the sofa's,
        // 0.4 m below it.
        let floor: Vec<[f32; 3]> = face(1.2, 1.6).iter().map(|p| [p[0], p[1], 0.0]).collect();
        m.observe(&[sofa(floor)], |_| false, 6);
        assert_eq!(m.landmarks.len(), 4);
    }

    #[test]
    fn categories_match_ignoring_case_as_lowercased_text_does() {
        for (a, b) in [
            ("chair", "Chair"),
            ("TV", "tv"),
            ("Étagère", "étagère"),
            ("ß", "ß"),
        ] {
            assert_eq!(
                same_category(a, b),
                a.to_lowercase() == b.to_lowercase(),
                "{a} {b}"
            );
            assert!(same_category(a, b), "{a} {b}");
        }
        assert!(!same_category("chair", "chairs"));
        assert!(!same_category("sofa", "chair"));
    }
}
