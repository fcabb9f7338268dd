//! The ceiling of GLaM Nav's map scoring (`oracle-map`): its frontier score with the predicted
//! map replaced by the truth and the waypoint term off. At each of the nearest Q reachable
//! frontiers (where `GlamExplorer` asks), the truth is what going there reveals, as the
//! slicer's frontier queries define it: the mean feature of the token voxels within the query
//! radius of the frontier's target that the memory will hold once they are seen and does not
//! hold yet. "Once seen" is the scene seen from every `spacing` metres of its free floor with
//! all four views, fused by the recordings' perception (`data::MapConfig`), so the features
//! are the memory's own, not the scene's labels. A frontier that reveals nothing scores the
//! lowest cosine. A perfect predictor can do no better than this with the same score; a
//! better score can.

use rustc_hash::FxHashSet;

use crate::data::{MapConfig, QUERY_RADIUS};
use crate::robot::{Observation, Pose};
use crate::sim::{Simulator, CELL};
use crate::tokens::{map_tokens, StepTokens};

use super::check::cosine;
use super::{ExploreContext, Explorer, NavError};

/// Metres between the places the full map is seen from.
pub const FULL_MAP_SPACING: f32 = 1.0;

pub struct OracleMap {
    /// The scene's token voxels as the memory holds them once everything is seen.
    pub full: StepTokens,
    pub token_size: f32,
    /// Frontiers asked about per decision (GLaM's Q).
    pub queries: usize,
}

/// A token voxel's key.
fn key(c: [f32; 3], token_size: f32) -> [i32; 3] {
    c.map(|v| (v / token_size).floor() as i32)
}

impl OracleMap {
    /// The full map of the episode `sim` was reset on, at D_f `d_f` and `token_size`.
    pub fn of(sim: &Simulator, d_f: usize, token_size: f32, queries: usize) -> Option<Self> {
        let (scene, grid) = (sim.scene()?, sim.grid()?);
        let map = MapConfig::new(d_f, token_size, sim.config.rig.max_depth);
        let mut perception = map.perception(scene);
        let mut memory = map.memory();
        let step = (FULL_MAP_SPACING / CELL).round().max(1.0) as usize;
        let mut seen = 0u32;
        for cy in (0..grid.h).step_by(step) {
            for cx in (0..grid.w).step_by(step) {
                let [x, y] = grid.centre(cy * grid.w + cx);
                if !grid.is_free(x, y) {
                    continue;
                }
                let pose = Pose { x, y, yaw: 0.0 };
                let obs = Observation {
                    step: seen,
                    pose,
                    robot_to_world: pose.robot_to_world(),
                    frames: sim.config.rig.render(scene, &pose),
                    detections: vec![],
                    collided: false,
                    done: false,
                };
                perception
                    .update(&mut memory, &obs, u64::from(seen), &mut Default::default())
                    .ok()?;
                seen += 1;
            }
        }
        Some(Self {
            full: map_tokens(&memory.voxels, token_size),
            token_size,
            queries,
        })
    }

    /// The truth at a frontier target: the mean feature of the full map's token voxels within
    /// the query radius that `held` (the memory's token voxels now) lacks.
    fn revealed(&self, target: [f32; 2], held: &FxHashSet<[i32; 3]>, d: usize) -> Option<Vec<f32>> {
        let mut sum = vec![0.0f64; d];
        let mut n = 0usize;
        for (i, c) in self.full.centers.iter().enumerate() {
            if (c[0] - target[0]).hypot(c[1] - target[1]) > QUERY_RADIUS
                || held.contains(&key(*c, self.token_size))
            {
                continue;
            }
            n += 1;
            for (s, &f) in sum.iter_mut().zip(&self.full.features[i * d..(i + 1) * d]) {
                *s += f64::from(f);
            }
        }
        (n > 0).then(|| sum.iter().map(|s| (s / n as f64) as f32).collect())
    }
}

impl Explorer for OracleMap {
    fn name(&self) -> String {
        "oracle-map".into()
    }

    fn subgoal(&mut self, ctx: &ExploreContext) -> Result<Option<[f32; 2]>, NavError> {
        let reach = ctx.reachable();
        let d = ctx.goal_feature.len();
        let held: FxHashSet<[i32; 3]> = map_tokens(&ctx.memory.voxels, self.token_size)
            .centers
            .iter()
            .map(|&c| key(c, self.token_size))
            .collect();
        let per_path = ctx.score_weights[1];
        let score = |(f, path): &(&crate::planner::Frontier, f32)| {
            let cos = self
                .revealed(f.target, &held, d)
                .map_or(-1.0, |t| cosine(&t, ctx.goal_feature));
            cos - per_path * path
        };
        Ok(reach
            .iter()
            .take(self.queries)
            .map(|r| (r.0.target, score(r)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(t, _)| t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_truth_at_a_frontier_is_the_mean_of_the_voxels_near_it_not_yet_held() {
        let ts = 0.1;
        // Voxels along x at y = 0, feature [x, 1].
        let centers: Vec<[f32; 3]> = (0..40)
            .map(|i| [0.1 * i as f32 + 0.05, 0.05, 0.05])
            .collect();
        let features = centers.iter().flat_map(|c| [c[0], 1.0]).collect();
        let oracle = OracleMap {
            full: StepTokens {
                centers: centers.clone(),
                features,
                frontier: vec![],
            },
            token_size: ts,
            queries: 4,
        };
        // The memory holds the first 25 voxels (x < 2.5 m).
        let held: FxHashSet<[i32; 3]> = centers[..25].iter().map(|&c| key(c, ts)).collect();
        // Within 1 m of (2.0, 0): x in [1.0, 3.0]; not held: x in [2.5, 3.0], voxels 25..=29.
        let t = oracle.revealed([2.0, 0.0], &held, 2).unwrap();
        let want = (25..30).map(|i| 0.1 * i as f32 + 0.05).sum::<f32>() / 5.0;
        assert!((t[0] - want).abs() < 1e-6 && t[1] == 1.0, "{t:?}");
        // Near x = 0.5 everything is held: nothing to reveal.
        assert!(oracle.revealed([0.5, 0.0], &held, 2).is_none());
    }
}
