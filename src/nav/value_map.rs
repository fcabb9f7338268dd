//! The VLFM baseline (Yokoyama et al., 2024): a 2-D value map of how much what each view shows
//! relates to the goal, fused over time with a confidence that falls off from the optical
//! axis, and the frontier of highest value chosen (the nearest among near-ties).
//!
//! Kept from the paper: one score per image (here the cosine between the goal's text feature
//! and the view's mean pixel feature, in place of BLIP-2's image-text matching), written over
//! the floor the view sees, with confidence `cos²(θ / (FOV / 2) · π / 2)` at angle θ from the
//! optical axis, and fused as `v = (c v + c' v') / (c + c')`, `c = (c² + c'²) / (c + c')`.
//! Left out: the object detectors and their own stopping rule (verification, planning and
//! control are the agent's, shared with every explorer), and the learned PointNav policy.

use std::collections::HashMap;

use nalgebra::Isometry3;

use crate::perception::DepthView;

use super::check::cosine;
use super::explore::{ExploreContext, Explorer};
use super::NavError;

/// Value map cell (m).
const CELL: f32 = 0.1;
/// Frontiers within this much of the best value are near-ties, of which the nearest is taken.
const TIE: f32 = 0.02;

#[derive(Default)]
pub struct ValueMap {
    /// Per cell, (value, confidence).
    cells: HashMap<[i32; 2], (f32, f32)>,
}

impl ValueMap {
    fn key(p: [f32; 2]) -> [i32; 2] {
        p.map(|v| (v / CELL).floor() as i32)
    }

    /// The value at `p` (0 where nothing was seen).
    pub fn value(&self, p: [f32; 2]) -> f32 {
        self.cells.get(&Self::key(p)).map_or(0.0, |c| c.0)
    }

    /// Fuses one view: its score over the floor each of its pixel columns sees, out to the
    /// farthest valid point of the column.
    pub fn observe(
        &mut self,
        view: &DepthView,
        robot_to_world: &Isometry3<f32>,
        goal_feature: &[f32],
        max_range: f32,
    ) {
        let k = view.intrinsics;
        let d_f = goal_feature.len();
        let mut mean = vec![0.0f32; d_f];
        let mut far = vec![0.0f32; k.width];
        let mut ends = vec![[0.0f32; 2]; k.width];
        let mut n = 0usize;
        let o = view.origin(robot_to_world);
        for v in (0..k.height).step_by(2) {
            for u in (0..k.width).step_by(2) {
                let Some(p) = view.pixel_point(u, v, robot_to_world, max_range) else {
                    continue;
                };
                mean.iter_mut()
                    .zip(view.feature(u, v, d_f))
                    .for_each(|(a, b)| *a += b);
                n += 1;
                let d = (p[0] - o[0]).hypot(p[1] - o[1]);
                if d > far[u] {
                    far[u] = d;
                    ends[u] = [p[0], p[1]];
                }
            }
        }
        if n == 0 {
            return;
        }
        let score = cosine(&mean, goal_feature);
        let half_fov = (0.5 * k.width as f32 / k.fx).atan();
        let mut seen: HashMap<[i32; 2], f32> = HashMap::new();
        for u in (0..k.width).step_by(2).filter(|&u| far[u] > 0.0) {
            let theta = ((u as f32 - k.cx) / k.fx).atan();
            let c = (theta / half_fov * std::f32::consts::FRAC_PI_2)
                .cos()
                .powi(2)
                .max(1e-3);
            let steps = (far[u] / (0.5 * CELL)).ceil() as usize;
            for s in 0..=steps {
                let t = s as f32 / steps.max(1) as f32;
                let p = [
                    o[0] + t * (ends[u][0] - o[0]),
                    o[1] + t * (ends[u][1] - o[1]),
                ];
                let e = seen.entry(Self::key(p)).or_insert(0.0);
                *e = e.max(c);
            }
        }
        for (key, c) in seen {
            let cell = self.cells.entry(key).or_insert((0.0, 0.0));
            let (v0, c0) = *cell;
            *cell = (
                (c0 * v0 + c * score) / (c0 + c),
                (c0 * c0 + c * c) / (c0 + c),
            );
        }
    }
}

/// Frontiers chosen by the value map.
#[derive(Default)]
pub struct ValueFrontier {
    pub map: ValueMap,
}

impl Explorer for ValueFrontier {
    fn name(&self) -> String {
        "vlfm".into()
    }

    fn reset(&mut self) {
        self.map = ValueMap::default();
    }

    fn observe(
        &mut self,
        views: &[DepthView],
        robot_to_world: &Isometry3<f32>,
        goal_feature: &[f32],
        max_range: f32,
    ) {
        for v in views {
            self.map.observe(v, robot_to_world, goal_feature, max_range);
        }
    }

    fn subgoal(&mut self, ctx: &ExploreContext) -> Result<Option<[f32; 2]>, NavError> {
        let reach = ctx.reachable();
        let best = reach
            .iter()
            .map(|(f, _)| self.map.value(f.target))
            .fold(f32::NEG_INFINITY, f32::max);
        // `reach` is nearest first.
        Ok(reach
            .iter()
            .find(|(f, _)| self.map.value(f.target) >= best - TIE)
            .map(|(f, _)| f.target))
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};

    use super::*;
    use crate::perception::Features;
    use crate::robot::Intrinsics;

    /// A camera 1 m up looking along the robot's x axis, every pixel 2 m deep (so each column
    /// sees the floor out to 2 m along its ray), every pixel's feature `f`.
    fn fuse(map: &mut ValueMap, f: &[f32], goal: &[f32]) {
        let (w, h) = (9, 5);
        let r = Rotation3::from_matrix_unchecked(Matrix3::new(
            0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
        ));
        let camera_to_robot = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 1.0),
            UnitQuaternion::from_rotation_matrix(&r),
        );
        let depth = vec![2.0f32; w * h];
        let features: Vec<f32> = (0..w * h).flat_map(|_| f.iter().copied()).collect();
        let view = DepthView {
            name: "front",
            intrinsics: Intrinsics {
                fx: 4.0,
                fy: 4.0,
                cx: 4.0,
                cy: 2.0,
                width: w,
                height: h,
            },
            camera_to_robot,
            depth: &depth,
            features: Features::per_pixel(&features),
        };
        map.observe(&view, &Isometry3::identity(), goal, 10.0);
    }

    #[test]
    fn views_fuse_by_their_confidence_weighted_mean() {
        let goal = [1.0, 0.0];
        let (a, b) = ([1.0, 0.0], [0.6, 0.8]);
        let (sa, sb) = (1.0, 0.6);
        let mut map = ValueMap::default();
        fuse(&mut map, &a, &goal);
        fuse(&mut map, &b, &goal);
        // On the optical axis the confidence is cos²(0) = 1 in both views: the plain mean, and
        // confidence (1 + 1) / (1 + 1) = 1.
        let on_axis = map.cells[&ValueMap::key([1.0, 0.0])];
        assert!((on_axis.0 - 0.5 * (sa + sb)).abs() < 1e-6, "{on_axis:?}");
        assert!((on_axis.1 - 1.0).abs() < 1e-6, "{on_axis:?}");
        // Column 0 is at θ = atan(4 / 4) = 45° off the axis of a half field of view of
        // atan(4.5 / 4): both views give it the same confidence c, so again the mean, and
        // confidence (c² + c²) / (c + c) = c.
        let theta = std::f32::consts::FRAC_PI_4;
        let c = (theta / (4.5f32 / 4.0).atan() * std::f32::consts::FRAC_PI_2)
            .cos()
            .powi(2);
        // 1.9 m along that ray, 1.9 cos 45° ahead and as far to the right.
        let d = 1.9 * theta.cos();
        let edge = map.cells[&ValueMap::key([d, -d])];
        assert!((edge.0 - 0.5 * (sa + sb)).abs() < 1e-6, "{edge:?}");
        assert!((edge.1 - c).abs() < 1e-5, "{edge:?} vs {c}");
        // A third view of score sa at the edge: (c * v + c * sa) / (c + c) with v the mean.
        fuse(&mut map, &a, &goal);
        let edge3 = map.cells[&ValueMap::key([d, -d])];
        let want = (c * 0.5 * (sa + sb) + c * sa) / (2.0 * c);
        assert!((edge3.0 - want).abs() < 1e-5, "{edge3:?} vs {want}");
    }
}
