//! What the planning expert (`nav/expert.rs`) reads of the unexplored: at the frontiers it asks
//! about, a score of what going there would reveal, and where the robot should head. GLaM
//! gives both from one forward pass; `nav/oracle_map.rs` gives the truth in the map's place.

use std::sync::Arc;

use crate::model::{Glam, Sample};
use crate::tokens::query_coord;

use super::{ExploreContext, NavError};

/// A prediction at the places asked about.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    /// Per place asked about, in order: the score of what going there will reveal for the
    /// goal's text feature (`AgentConfig::place_score`; for GLaM over the horizon, as
    /// `PlaceScore::over_horizon` reads it);
    /// None where nothing is revealed and the score is the cosine.
    pub map: Vec<Option<f32>>,
    /// The last predicted waypoint (world x, y), where the predictor gives one.
    pub waypoint: Option<[f32; 2]>,
}

/// Predicts what the places the expert asks about (the frontiers' targets, or a lattice
/// around them: `tokens::lattice`) will reveal.
pub trait Predictor: Send {
    /// How many frontiers it is asked about per decision (the nearest reachable, by path).
    fn queries(&self) -> usize;
    fn predict(&mut self, ctx: &ExploreContext, asked: &[[f32; 2]])
        -> Result<Prediction, NavError>;
    /// Whether it reads the map-token history (so the agent keeps one).
    fn needs_history(&self) -> bool {
        false
    }
    /// The time its predictions took so far (ms).
    fn predictor_ms(&self) -> f64 {
        0.0
    }
}

/// GLaM: the sample is the memory's token history, the goal and the pose; the queries are the
/// places asked about, each at every horizon step.
pub struct GlamPredictor {
    pub glam: Arc<Glam>,
    goal_ids: Option<(String, Vec<i64>)>,
    predictor_ms: f64,
}

impl GlamPredictor {
    pub fn new(glam: Arc<Glam>) -> Self {
        Self {
            glam,
            goal_ids: None,
            predictor_ms: 0.0,
        }
    }
}

impl Predictor for GlamPredictor {
    fn queries(&self) -> usize {
        self.glam.config.q
    }

    fn needs_history(&self) -> bool {
        true
    }

    fn predictor_ms(&self) -> f64 {
        self.predictor_ms
    }

    fn predict(
        &mut self,
        ctx: &ExploreContext,
        asked: &[[f32; 2]],
    ) -> Result<Prediction, NavError> {
        if asked.is_empty() {
            return Ok(Prediction {
                map: vec![],
                waypoint: None,
            });
        }
        let t = std::time::Instant::now();
        let cfg = &self.glam.config;
        if self.goal_ids.as_ref().is_none_or(|(g, _)| g != ctx.goal) {
            self.goal_ids = Some((ctx.goal.to_string(), self.glam.tokenize(ctx.goal)?));
        }
        let goal_ids = self
            .goal_ids
            .as_ref()
            .map(|g| g.1.clone())
            .unwrap_or_default();
        let to_world = ctx.pose.robot_to_world();
        let mut inputs = ctx.history.assemble(&to_world);
        let lim = cfg.max_abs_coord;
        inputs.drop_beyond(lim);
        let sample = Sample {
            map_features: inputs.features,
            map_coords: inputs.coords,
            map_mask: inputs.mask,
            map_cells: inputs.cells,
            goal_mask: vec![true; goal_ids.len()],
            goal_ids,
            pose: [
                ctx.pose.x,
                ctx.pose.y,
                ctx.pose.yaw.sin(),
                ctx.pose.yaw.cos(),
            ],
        };
        let to_robot = to_world.inverse();
        // Every place, whatever the model's Q: each query reads the context prefilled once
        // alone (`Glam::read`), so places past Q cost reads, not prefills.
        let coords: Vec<[i32; 3]> = asked
            .iter()
            .map(|&p| query_coord(p, &to_robot, cfg.token_size, lim))
            .collect();
        let queries: Vec<[i32; 3]> = (0..cfg.f).flat_map(|_| coords.clone()).collect();
        let pred = self.glam.predict(&sample, &queries)?;
        self.predictor_ms += t.elapsed().as_secs_f64() * 1e3;
        let (d, n) = (cfg.d_f, asked.len());
        let map = (0..n)
            .map(|j| {
                let steps = (0..cfg.f).map(|f| &pred.future_map[(f * n + j) * d..][..d]);
                ctx.config.place_score.over_horizon(steps, ctx.goal_feature)
            })
            .collect();
        let last = (cfg.f - 1) * 3;
        let wp =
            to_world * nalgebra::Point3::new(pred.waypoints[last], pred.waypoints[last + 1], 0.0);
        Ok(Prediction {
            map,
            waypoint: Some([wp.x, wp.y]),
        })
    }
}
