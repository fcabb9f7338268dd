//! The ceiling of GLaM Nav's choice (`oracle-map`): the planning expert (`nav/expert.rs`)
//! with the truth in the predicted map's place and the waypoint term off. At each place asked
//! about (the nearest Q reachable frontiers' targets, where GLaM is asked, or the lattice
//! around them: `AgentConfig::place_spacing`), the truth is what going there
//! reveals, as the slicer's frontier queries define it: the mean feature of the token voxels
//! within the query radius (`AgentConfig::query_radius`, 1 m) of the place that
//! the memory will hold once they are seen and does not hold yet (`oracle-map-best`: the best
//! match among them, each match less `AgentConfig::query_decay` per metre from the target in
//! choosing it). "Once seen" is the scene
//! seen from every [`FULL_MAP_SPACING`] metres of its free floor with all four views, fused by
//! the recordings' perception (`data::MapConfig`), so the features are the memory's own, not
//! the scene's labels. A perfect predictor can do no better than
//! this with the same choice; a better choice can.

use rustc_hash::FxHashSet;

use crate::data::{MapConfig, Revealed};
use crate::robot::{Observation, Pose};
use crate::sim::{Simulator, CELL};
use crate::tokens::lod::key0 as key;
use crate::tokens::{map_tokens, FreshVoxels, StepTokens};

use super::check::cosine;
use super::predict::{Prediction, Predictor};
use super::{ExploreContext, NavError};

/// Metres between the places the full map is seen from.
pub const FULL_MAP_SPACING: f32 = 1.0;

pub struct OracleMap {
    /// The scene's token voxels as the memory holds them once everything is seen.
    pub full: StepTokens,
    pub revealed_as: Revealed,
    pub token_size: f32,
    /// Frontiers asked about per decision (GLaM's Q).
    pub queries: usize,
}

impl OracleMap {
    /// The full map of the episode `sim` was reset on, at D_f `d_f` and `token_size`.
    pub fn of(
        sim: &Simulator,
        d_f: usize,
        token_size: f32,
        queries: usize,
        revealed_as: Revealed,
    ) -> Option<Self> {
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
            revealed_as,
            token_size,
            queries,
        })
    }

    /// A place's score from what going there reveals (the full map's token voxels within
    /// the query radius that the memory lacks, `fresh`): GLaM Nav's score of a predicted
    /// feature (its cosine with the goal's text) given the truth's; None where nothing is.
    fn truth(
        &self,
        place: [f32; 2],
        (radius, decay): (f32, f32),
        fresh: &FreshVoxels,
        goal: &[f32],
    ) -> Option<f32> {
        self.revealed_as
            .feature(fresh.within(place, radius), goal, decay)
            .map(|f| cosine(&f, goal))
    }

    /// The full map's token voxels that `held` (the memory's token voxels now) lacks.
    fn fresh<'a>(&'a self, held: &FxHashSet<[i32; 3]>, d: usize, radius: f32) -> FreshVoxels<'a> {
        FreshVoxels::new(&self.full, d, radius, |i| {
            !held.contains(&key(self.full.centers[i], self.token_size))
        })
    }
}

impl Predictor for OracleMap {
    fn queries(&self) -> usize {
        self.queries
    }

    fn predict(
        &mut self,
        ctx: &ExploreContext,
        asked: &[[f32; 2]],
    ) -> Result<Prediction, NavError> {
        let held: FxHashSet<[i32; 3]> = map_tokens(&ctx.memory.voxels, self.token_size)
            .centers
            .iter()
            .map(|&c| key(c, self.token_size))
            .collect();
        let reach = (ctx.config.query_radius, ctx.config.query_decay);
        let fresh = self.fresh(&held, ctx.goal_feature.len(), reach.0);
        Ok(Prediction {
            map: asked
                .iter()
                .map(|&p| self.truth(p, reach, &fresh, ctx.goal_feature))
                .collect(),
            waypoint: None,
        })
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
            revealed_as: Revealed::Mean,
            token_size: ts,
            queries: 4,
        };
        // The memory holds the first 25 voxels (x < 2.5 m).
        let held: FxHashSet<[i32; 3]> = centers[..25].iter().map(|&c| key(c, ts)).collect();
        // Within 1 m of (2.0, 0): x in [1.0, 3.0]; not held: x in [2.5, 3.0], voxels 25..=29,
        // features [x, 1].
        let goal = [1.0, 1.0];
        let cos = |x: f32| (x + 1.0) / (2.0f32.sqrt() * (x * x + 1.0).sqrt());
        let xs: Vec<f32> = (25..30).map(|i| 0.1 * i as f32 + 0.05).collect();
        let mean = xs.iter().sum::<f32>() / 5.0;
        let fresh = oracle.fresh(&held, 2, 1.0);
        let got = oracle.truth([2.0, 0.0], (1.0, 0.0), &fresh, &goal).unwrap();
        assert!((got - cos(mean)).abs() < 1e-5, "{got} vs {}", cos(mean));
        let best = OracleMap {
            revealed_as: Revealed::Best,
            ..oracle
        };
        // The cosine with [1, 1] falls as x grows past 1: the nearest revealed voxel is best.
        let fresh = best.fresh(&held, 2, 1.0);
        let got = best.truth([2.0, 0.0], (1.0, 0.0), &fresh, &goal).unwrap();
        assert!((got - cos(xs[0])).abs() < 1e-5, "{got} vs {}", cos(xs[0]));
        // Near x = 0.5 everything is held: nothing to reveal.
        assert!(best.truth([0.5, 0.0], (1.0, 0.0), &fresh, &goal).is_none());
    }
}
