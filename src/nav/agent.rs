//! The GLaM Nav agent: perceive, verify, explore, plan, act. Memory is updated from real
//! observations only; predictions only choose where to go.

use std::time::Instant;

use crate::memory::{map_tokens, Detection, Landmark, Memory, Occupancy, TokenHistory};
use crate::planner::{frontiers, AStar, Controller, GlobalPlanner, PathFollower, PlanGrid};
use crate::sim::{Action, Observation, Pose};

use super::explore::{ExploreContext, Explorer};
use super::perception::Perception;
use super::{Agent, NavError, Timings};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AgentConfig {
    /// Ask the explorer for a new subgoal at least this often (steps).
    pub replan_every: u32,
    /// Record map tokens into the history every this many steps.
    pub history_every: u32,
    /// STOP within this distance (m) of the goal's extent, with the goal in view. The extent
    /// holds only points seen on the object, so the object itself is no farther.
    pub stop_radius: f32,
    /// A landmark of the goal category counts as verified from this confidence...
    pub verify_confidence: f32,
    /// ... and this many observations.
    pub verify_observations: u32,
    /// A verified landmark stays the target while its confidence is at least this.
    pub keep_confidence: f32,
    /// The robot's body height band (m) for the planning grid.
    pub body: [f32; 2],
    pub radius: f32,
    pub min_frontier_cells: usize,
    pub eye_height: f32,
    /// A point a forward step collided at stays blocked for this many steps, then is tried
    /// again: a block inflated by the robot's radius can close the only way out.
    pub blocked_steps: u64,
}

impl Default for AgentConfig {
    fn default() -> Self {
        Self {
            replan_every: 10,
            history_every: 5,
            stop_radius: 0.95,
            verify_confidence: 0.5,
            verify_observations: 2,
            keep_confidence: 0.25,
            body: [0.1, 1.5],
            radius: 0.18,
            min_frontier_cells: 4,
            eye_height: 0.88,
            blocked_steps: 40,
        }
    }
}

pub struct NavAgent {
    pub config: AgentConfig,
    pub perception: Perception,
    pub explorer: Box<dyn Explorer>,
    pub planner: AStar,
    pub controller: PathFollower,
    pub memory: Memory,
    pub history: TokenHistory,
    new_memory: Box<dyn Fn() -> (Memory, TokenHistory) + Send>,
    goal: String,
    goal_feature: Vec<f32>,
    subgoal: Option<[f32; 2]>,
    /// The goal landmark once verified: kept while the memory keeps it, so that a confidence
    /// dipping under the threshold at one missed view does not flip the agent between
    /// approaching and exploring at every step.
    verified: Option<u64>,
    since_plan: u32,
    excluded: Vec<[f32; 2]>,
    /// Points forward steps collided at, with the step.
    blocked: Vec<([f32; 2], u64)>,
    visited: Vec<[f32; 2]>,
    /// Subgoals visited so far (for pictures).
    pub subgoals: Vec<[f32; 2]>,
    waited: u32,
    step: u64,
    timings: Timings,
}

/// Distance in the floor plane from (x, y) to a landmark's extent.
fn to_extent(l: &Landmark, x: f32, y: f32) -> f32 {
    let [lo, hi] = l.extent;
    let dx = (lo[0] - x).max(x - hi[0]).max(0.0);
    let dy = (lo[1] - y).max(y - hi[1]).max(0.0);
    dx.hypot(dy)
}

impl NavAgent {
    /// An agent whose memory (and token history) `new_memory` makes afresh for each episode.
    pub fn new(
        config: AgentConfig,
        perception: Perception,
        explorer: Box<dyn Explorer>,
        new_memory: Box<dyn Fn() -> (Memory, TokenHistory) + Send>,
    ) -> Self {
        let (memory, history) = new_memory();
        Self {
            config,
            perception,
            explorer,
            planner: AStar::default(),
            controller: PathFollower::default(),
            memory,
            history,
            new_memory,
            goal: String::new(),
            goal_feature: vec![],
            subgoal: None,
            verified: None,
            since_plan: 0,
            excluded: vec![],
            blocked: vec![],
            visited: vec![],
            subgoals: vec![],
            waited: 0,
            step: 0,
            timings: Timings::default(),
        }
    }

    fn grid(&self) -> PlanGrid {
        let mut lo = [f32::INFINITY; 2];
        let mut hi = [f32::NEG_INFINITY; 2];
        let vs = self.memory.voxels.voxel_size;
        for (k, _) in self.memory.voxels.iter_unordered() {
            for a in 0..2 {
                lo[a] = lo[a].min(k[a] as f32 * vs);
                hi[a] = hi[a].max((k[a] + 1) as f32 * vs);
            }
        }
        for p in &self.visited {
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let (lo, hi) = ([lo[0] - 1.0, lo[1] - 1.0], [hi[0] + 1.0, hi[1] + 1.0]);
        let mut g = PlanGrid::from_voxels(
            &self.memory.voxels,
            lo,
            hi,
            self.config.body,
            self.config.radius,
            &self.visited,
        );
        for (b, _) in &self.blocked {
            g.block(*b);
        }
        g
    }

    /// The verified goal landmark: the one verified before while the memory keeps it with
    /// `keep_confidence` or more, else the nearest that passes verification now.
    fn target(&mut self, pose: &Pose) -> Option<Landmark> {
        let landmarks = &self.memory.landmarks.landmarks;
        let keep = self.config.keep_confidence;
        if let Some(l) = self.verified.and_then(|id| {
            landmarks
                .iter()
                .find(|l| l.id == id && l.confidence >= keep)
        }) {
            return Some(l.clone());
        }
        let l = landmarks
            .iter()
            .filter(|l| {
                l.category == self.goal
                    && l.confidence >= self.config.verify_confidence
                    && l.observations >= self.config.verify_observations
            })
            .min_by(|a, b| to_extent(a, pose.x, pose.y).total_cmp(&to_extent(b, pose.x, pose.y)))
            .cloned();
        self.verified = l.as_ref().map(|l| l.id);
        l
    }

    /// Passable cells from which to see `l` within the stop radius, nearest the robot first.
    fn approaches(&self, grid: &PlanGrid, l: &Landmark, pose: &Pose) -> Vec<[f32; 2]> {
        let eye = self.config.eye_height;
        let mut out: Vec<([f32; 2], f32)> = (0..grid.w * grid.h)
            .filter(|&i| grid.passable(i))
            .map(|i| grid.centre(i))
            .filter(|p| (0.2..=self.config.stop_radius - 0.1).contains(&to_extent(l, p[0], p[1])))
            .map(|p| (p, (p[0] - pose.x).hypot(p[1] - pose.y)))
            .collect();
        out.sort_by(|a, b| a.1.total_cmp(&b.1));
        out.into_iter()
            .map(|(p, _)| p)
            .filter(|p| self.sees(l, [p[0], p[1], eye]))
            .take(5)
            .collect()
    }

    /// Whether the memory shows nothing in the way from `eye` to `l`: no occupied voxel on the
    /// line to its centroid outside its own extent (which the line must enter).
    fn sees(&self, l: &Landmark, eye: [f32; 3]) -> bool {
        let map = &self.memory.voxels;
        let vs = map.voxel_size;
        let [lo, hi] = l.extent;
        let inside = |k: [i32; 3]| {
            (0..3).all(|a| {
                let c = (k[a] as f32 + 0.5) * vs;
                c >= lo[a] - vs && c <= hi[a] + vs
            })
        };
        let mut clear = true;
        map.traverse(eye, l.centroid, |k| {
            clear &= inside(k) || map.occupancy(k) != Occupancy::Occupied;
        });
        clear
    }

    fn in_view(&self, detections: &[Detection], l: &Landmark) -> bool {
        detections.iter().any(|d| {
            let n = d.points.len() as f32;
            let c = d.points.iter().fold([0.0f32; 3], |a, p| {
                [a[0] + p[0] / n, a[1] + p[1] / n, a[2] + p[2] / n]
            });
            d.category == l.category && (c[0] - l.centroid[0]).hypot(c[1] - l.centroid[1]) < 0.75
        })
    }

    /// The path to `to`, or None (and `to` excluded) when it cannot be reached.
    fn plan(&mut self, grid: &PlanGrid, pose: &Pose, to: [f32; 2]) -> Option<Vec<[f32; 2]>> {
        let t = Instant::now();
        let path = self.planner.plan(grid, [pose.x, pose.y], to);
        self.timings.planner_ms += t.elapsed().as_secs_f64() * 1e3;
        if path.is_none() {
            self.excluded.push(to);
        }
        path
    }

    fn drive(&mut self, pose: &Pose, path: &[[f32; 2]]) -> Action {
        let a = self.controller.next_action(pose, path);
        if self.controller.stuck() {
            if let Some(s) = self.subgoal.take() {
                self.excluded.push(s);
            }
            self.controller = PathFollower::default();
            return Action::TurnLeft;
        }
        a
    }
}

impl Agent for NavAgent {
    fn name(&self) -> String {
        self.explorer.name()
    }

    fn reset(&mut self, goal: &str) -> Result<(), NavError> {
        (self.memory, self.history) = (self.new_memory)();
        self.goal = goal.to_string();
        self.goal_feature = self.perception.service.text_feature(goal)?;
        self.subgoal = None;
        self.verified = None;
        self.since_plan = 0;
        self.excluded.clear();
        self.blocked.clear();
        self.visited.clear();
        self.subgoals.clear();
        self.waited = 0;
        self.step = 0;
        self.controller = PathFollower::default();
        Ok(())
    }

    fn act(&mut self, obs: &Observation) -> Result<Action, NavError> {
        self.step_once(obs)
    }

    fn timings(&self) -> Timings {
        Timings {
            predictor_ms: self.explorer.predictor_ms(),
            ..self.timings
        }
    }
}

impl NavAgent {
    /// Starts a new goal with a memory kept from before (a saved one, or this agent's own),
    /// so what was seen earlier can be gone back to.
    pub fn resume(&mut self, goal: &str, memory: Memory) -> Result<(), NavError> {
        self.reset(goal)?;
        // Steps go on from the memory's latest, so "last seen" stays in order.
        self.step = memory
            .landmarks
            .landmarks
            .iter()
            .map(|l| l.last_seen)
            .chain(memory.places.places.iter().map(|p| p.last_visit))
            .max()
            .unwrap_or(0);
        self.memory = memory;
        Ok(())
    }

    fn step_once(&mut self, obs: &Observation) -> Result<Action, NavError> {
        let pose = obs.pose;
        self.step += 1;
        let detections =
            self.perception
                .update(&mut self.memory, obs, self.step, &mut self.timings)?;
        if obs.collided {
            self.blocked
                .push((self.controller.collided(&pose), self.step));
            self.since_plan = self.config.replan_every;
        }
        let (now, keep) = (self.step, self.config.blocked_steps);
        self.blocked.retain(|&(_, at)| now - at < keep);
        self.visited.push([pose.x, pose.y]);
        if self.explorer.needs_history()
            && self.step % u64::from(self.config.history_every.max(1)) == 1
        {
            let t = Instant::now();
            self.history
                .push(map_tokens(&self.memory.voxels, self.history.token_size));
            self.timings.memory_ms += t.elapsed().as_secs_f64() * 1e3;
        }
        let t = Instant::now();
        let grid = self.grid();
        self.timings.planner_ms += t.elapsed().as_secs_f64() * 1e3;

        // Verification: go to a verified goal landmark; STOP only with it in view and near.
        if let Some(l) = self.target(&pose) {
            if to_extent(&l, pose.x, pose.y) <= self.config.stop_radius {
                // STOP on what is verified now, not on what was.
                if self.in_view(&detections, &l) && l.confidence >= self.config.verify_confidence {
                    return Ok(Action::Stop);
                }
                // Near but not seeing it (a missed detection): look again a few times.
                self.waited += 1;
                if self.waited <= 6 {
                    return Ok(Action::TurnLeft);
                }
            } else {
                self.waited = 0;
            }
            for to in self.approaches(&grid, &l, &pose) {
                if let Some(path) = self.plan(&grid, &pose, to) {
                    return Ok(self.drive(&pose, &path));
                }
            }
        }

        // Exploration.
        self.since_plan += 1;
        let reached = self
            .subgoal
            .is_some_and(|s| (s[0] - pose.x).hypot(s[1] - pose.y) < 0.5);
        if self.subgoal.is_none() || reached || self.since_plan >= self.config.replan_every {
            let t = Instant::now();
            let found = frontiers(&grid, self.config.min_frontier_cells);
            self.timings.planner_ms += t.elapsed().as_secs_f64() * 1e3;
            let ctx = ExploreContext {
                grid: &grid,
                frontiers: &found,
                pose,
                memory: &self.memory,
                history: &self.history,
                goal: &self.goal,
                goal_feature: &self.goal_feature,
                planner: &self.planner,
                excluded: &self.excluded,
            };
            self.subgoal = self.explorer.subgoal(&ctx)?;
            self.since_plan = 0;
            if let Some(s) = self.subgoal {
                self.subgoals.push(s);
            }
        }
        let Some(to) = self.subgoal else {
            // Nothing left to explore and no goal verified: look around (a missed detection may
            // come right, a new frontier open up); STOP only ever comes with the goal in view.
            return Ok(Action::TurnLeft);
        };
        match self.plan(&grid, &pose, to) {
            Some(path) => Ok(self.drive(&pose, &path)),
            None => {
                self.subgoal = None;
                Ok(Action::TurnLeft)
            }
        }
    }
}
