//! Exploration policies: where to go next when the goal is not yet verified. Each picks a
//! subgoal among what the planner can reach: the nearest frontier; GLaM's prediction (its
//! waypoint and its predicted map features at the frontiers, or one of the two, the paper's
//! ablations); the oracles, which know the goal, are in `nav/oracle.rs`.

use std::sync::Arc;

use nalgebra::Isometry3;

use crate::memory::{DepthView, Memory};
use crate::model::{Glam, Sample};
use crate::planner::{AStar, Frontier, GlobalPlanner, PlanGrid};
use crate::robot::Pose;
use crate::tokens::{query_coord, TokenHistory};

use super::check::cosine;
use super::NavError;

/// What an exploration policy sees.
pub struct ExploreContext<'a> {
    pub grid: &'a PlanGrid,
    pub frontiers: &'a [Frontier],
    pub pose: Pose,
    pub memory: &'a Memory,
    pub history: &'a TokenHistory,
    pub goal: &'a str,
    pub goal_feature: &'a [f32],
    pub planner: &'a AStar,
    /// Subgoals that failed (unreachable, or the robot got stuck): not to be picked again.
    pub excluded: &'a [[f32; 2]],
    /// Where the goal landmarks given up on are (`nav::Rejected`): not candidates again.
    pub rejected: &'a [[f32; 2]],
    /// A learned explorer's weights per metre: from its predicted waypoint, and of path
    /// (`AgentConfig::waypoint_weight`, `path_weight`).
    pub score_weights: [f32; 2],
    /// `AgentConfig::query_radius`.
    pub query_radius: f32,
    /// [`ExploreContext::reachable`], planned once for the explorer and the agent's decision
    /// log alike.
    pub reach: std::cell::OnceCell<Vec<(&'a Frontier, f32)>>,
}

impl<'a> ExploreContext<'a> {
    /// The frontiers the planner can reach, with their path lengths, nearest first.
    pub fn reachable(&self) -> &[(&'a Frontier, f32)] {
        self.reach.get_or_init(|| self.plan_reachable())
    }

    fn plan_reachable(&self) -> Vec<(&'a Frontier, f32)> {
        let from = [self.pose.x, self.pose.y];
        let mut out: Vec<(&'a Frontier, f32)> = self
            .frontiers
            .iter()
            .filter(|f| {
                self.excluded
                    .iter()
                    .all(|e| (e[0] - f.target[0]).hypot(e[1] - f.target[1]) > 0.5)
            })
            .filter_map(|f| {
                let p = self.planner.plan(self.grid, from, f.target)?;
                let len = p
                    .windows(2)
                    .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
                    .sum();
                Some((f, len))
            })
            .collect();
        out.sort_by(|a, b| a.1.total_cmp(&b.1));
        out
    }
}

/// Picks where to explore next.
pub trait Explorer: Send {
    fn name(&self) -> String;
    /// A subgoal (world x, y), or None when nothing is left to explore.
    fn subgoal(&mut self, ctx: &ExploreContext) -> Result<Option<[f32; 2]>, NavError>;
    /// Forgets the episode.
    fn reset(&mut self) {}
    /// Sees each observation's views, with their features, as perception fuses them.
    fn observe(
        &mut self,
        _views: &[DepthView],
        _robot_to_world: &Isometry3<f32>,
        _goal_feature: &[f32],
        _max_range: f32,
    ) {
    }
    /// Whether it reads the map-token history (so the agent keeps one).
    fn needs_history(&self) -> bool {
        false
    }
    /// The time its predictions took so far (ms).
    fn predictor_ms(&self) -> f64 {
        0.0
    }
}

/// The frontiers an explorer asks GLaM about per decision where no model gives its Q: the
/// shipped models' Q.
pub const QUERIES: usize = 16;

/// The nearest reachable frontier.
pub struct NearestFrontier;

impl Explorer for NearestFrontier {
    fn name(&self) -> String {
        "frontier".into()
    }

    fn subgoal(&mut self, ctx: &ExploreContext) -> Result<Option<[f32; 2]>, NavError> {
        Ok(ctx.reachable().first().map(|(f, _)| f.target))
    }
}

/// Which of GLaM's outputs the policy uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GlamOutputs {
    Both,
    /// The waypoint only (predicted map switched off).
    Waypoints,
    /// The predicted map only (waypoint switched off).
    Map,
}

/// GLaM as the exploration policy: the sample is the memory's token history, the goal and the
/// pose; the queries are the reachable frontiers (the nearest Q of them). A frontier scores the
/// best cosine between the goal's text feature and GLaM's predicted features there over the
/// horizon, less `waypoint_weight` per metre it lies from the last predicted waypoint and
/// `path_weight` per metre of path to it (`ExploreContext::score_weights`).
pub struct GlamExplorer {
    pub glam: Arc<Glam>,
    pub outputs: GlamOutputs,
    goal_ids: Option<(String, Vec<i64>)>,
    predictor_ms: f64,
}

impl GlamExplorer {
    pub fn new(glam: Arc<Glam>, outputs: GlamOutputs) -> Self {
        Self {
            glam,
            outputs,
            goal_ids: None,
            predictor_ms: 0.0,
        }
    }
}

impl Explorer for GlamExplorer {
    fn name(&self) -> String {
        match self.outputs {
            GlamOutputs::Both => "glam",
            GlamOutputs::Waypoints => "glam-waypoints",
            GlamOutputs::Map => "glam-map",
        }
        .into()
    }

    fn needs_history(&self) -> bool {
        true
    }

    fn predictor_ms(&self) -> f64 {
        self.predictor_ms
    }

    fn subgoal(&mut self, ctx: &ExploreContext) -> Result<Option<[f32; 2]>, NavError> {
        let reach = ctx.reachable();
        if reach.is_empty() {
            return Ok(None);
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
        let shown: Vec<&(&Frontier, f32)> = reach.iter().take(cfg.q).collect();
        let coords: Vec<[i32; 3]> = (0..cfg.q)
            .map(|j| {
                query_coord(
                    shown[j % shown.len()].0.target,
                    &to_robot,
                    cfg.token_size,
                    lim,
                )
            })
            .collect();
        let queries: Vec<[i32; 3]> = (0..cfg.f).flat_map(|_| coords.clone()).collect();
        let pred = self.glam.predict(&sample, &queries)?;
        self.predictor_ms += t.elapsed().as_secs_f64() * 1e3;
        let d = cfg.d_f;
        let map_score = |j: usize| {
            (0..cfg.f)
                .map(|f| {
                    let at = (f * cfg.q + j) * d;
                    cosine(&pred.future_map[at..at + d], ctx.goal_feature)
                })
                .fold(f32::NEG_INFINITY, f32::max)
        };
        let last = (cfg.f - 1) * 3;
        let wp =
            to_world * nalgebra::Point3::new(pred.waypoints[last], pred.waypoints[last + 1], 0.0);
        let from_wp = |f: &Frontier| (f.target[0] - wp.x).hypot(f.target[1] - wp.y);
        let [per_wp, per_path] = ctx.score_weights;
        let score = |j: usize| match self.outputs {
            GlamOutputs::Both => {
                map_score(j) - per_wp * from_wp(shown[j].0) - per_path * shown[j].1
            }
            GlamOutputs::Map => map_score(j),
            GlamOutputs::Waypoints => -from_wp(shown[j].0),
        };
        let best = (0..shown.len())
            .max_by(|&a, &b| score(a).total_cmp(&score(b)))
            .expect("at least one frontier");
        Ok(Some(shown[best].0.target))
    }
}
