//! Exploration policies: where to go next when the goal is not yet verified. Each picks a
//! subgoal among what the planner can reach: the nearest frontier here; GLaM Nav's planning
//! expert (`nav/expert.rs`), the baselines and the oracles in their own modules.

use nalgebra::Isometry3;

use crate::memory::Memory;
use crate::perception::DepthView;
use crate::planner::{AStar, Frontier, GlobalPlanner, PlanGrid};
use crate::robot::Pose;
use crate::tokens::TokenHistory;

use super::{AgentConfig, NavError};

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
    /// The agent's settings: the weights of the planning expert's choice, the oracle map's
    /// query radius.
    pub config: &'a AgentConfig,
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
                Some((f, path_length(&p)))
            })
            .collect();
        out.sort_by(|a, b| a.1.total_cmp(&b.1));
        out
    }
}

/// A planned path's length (m).
pub fn path_length(path: &[[f32; 2]]) -> f32 {
    path.windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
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
    /// The places (world x, y) its predictor was asked about at its latest choice; none where
    /// it asks nothing.
    fn asked(&self) -> &[[f32; 2]] {
        &[]
    }
    /// Of those, the ones its predictor gave a score: all of them for a model; for
    /// `oracle-map`, the places with something left to reveal.
    fn answered(&self) -> &[[f32; 2]] {
        &[]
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
