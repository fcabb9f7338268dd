//! The ceiling of GLaM Nav's choice (`oracle-map`): the planning expert (`nav/expert.rs`)
//! with the truth in the predicted map's place and the waypoint term off. At each place asked
//! about (the nearest Q reachable frontiers' targets, where GLaM is asked, or the lattice
//! around them: `AgentConfig::place_spacing`), the truth is what going there
//! reveals, as the slicer's frontier queries define it: the mean feature of the token voxels
//! within the query radius (`AgentConfig::query_radius`, 1 m) of the place that
//! the memory will hold once they are seen and does not hold yet (`oracle-map-best`: the best
//! match among them, each match less `AgentConfig::query_decay` per metre from the target in
//! choosing it). "Once seen" is `nav::MapConfig::full_map`: the scene seen from all over its
//! free floor by the recordings' perception, so the features are the memory's own, not the
//! scene's labels. A perfect predictor can do no better than this with the same choice; a
//! better choice can.

use super::MapConfig;
use crate::sim::Simulator;
use crate::tokens::{map_tokens, FreshVoxels, StepTokens};

use super::predict::{Prediction, Predictor};
use super::PlaceScore;
use super::{ExploreContext, NavError};

/// How the token voxels that going to a frontier reveals become one feature, the target of a
/// frontier query (and the truth of `oracle-map`, `nav/oracle_map.rs`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Revealed {
    /// Their mean feature.
    #[default]
    Mean,
    /// The feature of the one most like the goal's text (the best cosine; the first of equals):
    /// whether something that looks like the goal is there, which a mean over the floor and
    /// walls around it dilutes.
    Best,
}

impl Revealed {
    /// The feature of `revealed` (each voxel's distance in metres from the frontier's target,
    /// and its D_f = `goal.len()` floats), None for none. `decay` is what a voxel's match
    /// loses per metre of that distance in choosing [`Revealed::Best`]'s voxel: how far behind
    /// the frontier the goal-like thing lies, which a radius alone does not tell.
    pub fn feature<'a>(
        self,
        revealed: impl Iterator<Item = (f32, &'a [f32])>,
        goal: &[f32],
        decay: f32,
    ) -> Option<Vec<f32>> {
        match self {
            Self::Mean => {
                let mut sum = vec![0.0f64; goal.len()];
                let mut n = 0usize;
                for (_, f) in revealed {
                    n += 1;
                    sum.iter_mut().zip(f).for_each(|(s, &v)| *s += f64::from(v));
                }
                (n > 0).then(|| sum.iter().map(|s| (s / n as f64) as f32).collect())
            }
            Self::Best => revealed
                .map(|(d, f)| (super::cosine(f, goal) - decay * d, f))
                .fold(None, |best: Option<(f32, &[f32])>, o| match best {
                    Some(b) if b.0 >= o.0 => Some(b),
                    _ => Some(o),
                })
                .map(|(_, f)| f.to_vec()),
        }
    }
}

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
        let map = MapConfig::new(d_f, token_size, sim.config.rig.max_depth);
        Some(Self {
            full: map.full_map(sim).ok()?,
            revealed_as,
            token_size,
            queries,
        })
    }

    /// A place's score from what going there reveals (the full map's token voxels within
    /// the query radius that the memory lacks, `fresh`): GLaM Nav's score of a predicted
    /// feature (`AgentConfig::place_score`) given the truth's; with the cosine, None where
    /// nothing is.
    fn truth(
        &self,
        place: [f32; 2],
        (radius, decay, score): (f32, f32, PlaceScore),
        fresh: &FreshVoxels,
        goal: &[f32],
    ) -> Option<f32> {
        let mut revealed = self
            .revealed_as
            .feature(fresh.within(place, radius), goal, decay);
        if let (PlaceScore::Expected, Some(f)) = (score, revealed.as_mut()) {
            super::unit(f);
        }
        score.of(revealed.as_deref(), goal)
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
        let held = map_tokens(&ctx.memory.voxels, self.token_size);
        let c = ctx.config;
        let reach = (c.query_radius, c.query_decay, c.place_score);
        let fresh = FreshVoxels::unheld(
            &self.full,
            &held,
            (ctx.goal_feature.len(), self.token_size),
            reach.0,
        );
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
    fn a_decay_per_metre_trades_a_better_match_against_its_distance() {
        let goal = [1.0, 0.0];
        // cos 0.9 at 3 m, cos 0.7 at 0.5 m (unit features).
        let far = [0.9, (1.0f32 - 0.81).sqrt()];
        let near = [0.7, (1.0f32 - 0.49).sqrt()];
        let voxels = || [(3.0, &far[..]), (0.5, &near[..])].into_iter();
        let best = |decay| Revealed::Best.feature(voxels(), &goal, decay).unwrap();
        // No decay: the better match. 0.1 per metre: 0.9 - 0.3 < 0.7 - 0.05.
        assert_eq!(best(0.0), far.to_vec());
        assert_eq!(best(0.1), near.to_vec());
        // The mean takes every voxel, whatever the decay.
        let mean = Revealed::Mean.feature(voxels(), &goal, 0.1).unwrap();
        let want = [0.8, (far[1] + near[1]) / 2.0];
        assert!(
            mean.iter().zip(want).all(|(m, w)| (m - w).abs() < 1e-6),
            "{mean:?}"
        );
        assert!(Revealed::Best.feature([].into_iter(), &goal, 0.1).is_none());
    }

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
        let held = StepTokens {
            centers: centers[..25].to_vec(),
            features: vec![0.0; 50],
            frontier: vec![],
        };
        // Within 1 m of (2.0, 0): x in [1.0, 3.0]; not held: x in [2.5, 3.0], voxels 25..=29,
        // features [x, 1].
        let goal = [1.0, 1.0];
        let cos = |x: f32| (x + 1.0) / (2.0f32.sqrt() * (x * x + 1.0).sqrt());
        let xs: Vec<f32> = (25..30).map(|i| 0.1 * i as f32 + 0.05).collect();
        let mean = xs.iter().sum::<f32>() / 5.0;
        let fresh = FreshVoxels::unheld(&oracle.full, &held, (2, ts), 1.0);
        let got = oracle
            .truth([2.0, 0.0], (1.0, 0.0, PlaceScore::Cosine), &fresh, &goal)
            .unwrap();
        assert!((got - cos(mean)).abs() < 1e-5, "{got} vs {}", cos(mean));
        let best = OracleMap {
            revealed_as: Revealed::Best,
            ..oracle
        };
        // The cosine with [1, 1] falls as x grows past 1: the nearest revealed voxel is best.
        let fresh = FreshVoxels::unheld(&best.full, &held, (2, ts), 1.0);
        let got = best
            .truth([2.0, 0.0], (1.0, 0.0, PlaceScore::Cosine), &fresh, &goal)
            .unwrap();
        assert!((got - cos(xs[0])).abs() < 1e-5, "{got} vs {}", cos(xs[0]));
        // Near x = 0.5 everything is held: nothing to reveal.
        assert!(best
            .truth([0.5, 0.0], (1.0, 0.0, PlaceScore::Cosine), &fresh, &goal)
            .is_none());
        // Scored by the dot product with the goal's unit feature: (x + 1) / sqrt(2), and 0
        // where nothing is to reveal.
        let dot = (1.0, 0.0, PlaceScore::Dot);
        let got = best.truth([2.0, 0.0], dot, &fresh, &goal).unwrap();
        let want = (xs[0] + 1.0) / 2.0f32.sqrt();
        assert!((got - want).abs() < 1e-5, "{got} vs {want}");
        assert_eq!(best.truth([0.5, 0.0], dot, &fresh, &goal), Some(0.0));
        // Expected: the truth as a unit feature scores its cosine, nothing -1.
        let expected = (1.0, 0.0, PlaceScore::Expected);
        let got = best.truth([2.0, 0.0], expected, &fresh, &goal).unwrap();
        assert!((got - cos(xs[0])).abs() < 1e-5, "{got} vs {}", cos(xs[0]));
        assert_eq!(best.truth([0.5, 0.0], expected, &fresh, &goal), Some(-1.0));
        // A predicted half-length feature along the goal (what to reveal certain, whether
        // anything is even odds) scores 0.5 - (1 - 0.5) = 0.5 * 1 + 0.5 * -1; a zero one -1.
        let g = [1.0f32, 1.0];
        let half = [0.5 / 2.0f32.sqrt(), 0.5 / 2.0f32.sqrt()];
        let got = PlaceScore::Expected.of(Some(&half), &g).unwrap();
        assert!(got.abs() < 1e-6, "{got}");
        assert_eq!(PlaceScore::Expected.of(Some(&[0.0, 0.0]), &g), Some(-1.0));
        // Over a horizon whose early step predicts the goal itself and whose last step
        // predicts nothing: the cosine takes the best step (1), the expected score the last
        // (-1), and the dot the last's 0.
        let steps = [&g[..], &[0.0, 0.0]];
        let over = |s: PlaceScore| s.over_horizon(steps.into_iter(), &g);
        assert!((over(PlaceScore::Cosine).unwrap() - 1.0).abs() < 1e-6);
        assert_eq!(over(PlaceScore::Expected), Some(-1.0));
        assert_eq!(over(PlaceScore::Dot), Some(0.0));
    }
}
