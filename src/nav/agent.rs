//! The GLaM Nav agent: perceive, verify, explore, plan, act. Memory is updated from real
//! observations only; predictions only choose where to go.

use std::time::Instant;

use crate::memory::{same_category, Landmark, Memory, Occupancy};
use crate::perception::Detection;
use crate::planner::{
    frontiers, map_frontier, AStar, Controller, GlobalPlanner, PathFollower, PlanGrid,
};
use crate::robot::{Action, Observation, Pose};
use crate::tokens::{map_tokens, TokenHistory};

use super::check::{look_alikes, Check, LookAlikeRule, Verdict};
use super::config::AgentConfig;
use super::explore::{ExploreContext, Explorer};
use super::revisit::least_recently_observed;
use super::votes::{self, LabelVotes, Tally};
use super::{Agent, NavError, Timings};
use crate::perception::Perception;
/// One choice of the explorer: the subgoal it chose and the nearest reachable frontier.
#[derive(Clone, Debug, PartialEq)]
pub struct Decision {
    pub chosen: [f32; 2],
    pub nearest: [f32; 2],
    /// The floor-plane distances from the robot (m) of the places the explorer's predictor was
    /// asked about; for an explorer that asks none, of those one that asks GLaM would ask
    /// about: the nearest [`super::explore::QUERIES`] reachable frontiers (by path).
    pub asked_m: Vec<f32>,
    /// Of those, the ones its predictor gave a score ([`super::Explorer::answered`]).
    pub answered_m: Vec<f32>,
}

/// What the agent is doing at a step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// No step yet.
    #[default]
    Start,
    /// Going to the explorer's subgoal.
    Explore,
    /// Going to (or looking again for) the verified goal landmark.
    Approach,
    /// No frontier left: going closer to a goal detection not verified, or to space seen only
    /// from afar.
    Revisit,
    /// Nothing to go to: turning on the spot, in case a detection comes right.
    Look,
    Stop,
}

/// The agent's state after its latest step, for a caller to show or log.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AgentState {
    pub mode: Mode,
    /// Where it is going (the explorer's subgoal, or the fallback's place).
    pub subgoal: Option<[f32; 2]>,
    /// The verified goal landmark, and its label votes.
    pub verified: Option<Landmark>,
    pub votes: Option<Tally>,
    /// The frontier targets found at the latest replanning.
    pub frontiers: Vec<[f32; 2]>,
    /// The goal landmarks given up on so far.
    pub rejected: Vec<Rejected>,
}

/// Why a goal landmark was given up on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rejection {
    /// Seen as something else from as many viewpoints as it was seen as the goal.
    Votes,
    /// Its fused feature is not the goal's (`AgentConfig::check_similarity`).
    Features,
}

/// A goal landmark given up on, with its evidence: not verified, approached or gone back to
/// again. One rejected by its votes is taken up again once two more viewpoints see it as the
/// goal than as something else; one rejected by its features once the check's verdict is no
/// longer against it (close views that outweigh a look-alike's nearer text, a fused feature
/// that has moved).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Rejected {
    pub id: u64,
    pub at: [f32; 2],
    pub why: Rejection,
    pub votes: Tally,
    /// Its feature's cosine with the goal's text feature, and the category whose text it is
    /// nearest.
    pub similarity: f32,
    pub nearest: String,
}

/// What a forward step collided with: the point a step and a half ahead (beyond the robot's
/// own cell once inflated by its radius), or, where collisions come back, the robot's width
/// across its heading there; for `steps` steps from step `at`.
#[derive(Clone, Debug)]
struct Block {
    point: [f32; 2],
    wide: Option<[[f32; 2]; 2]>,
    at: u64,
    steps: u64,
}

/// A pose's cell (5 cm) and heading (one of 12), where a forward step collided.
type Bump = [i32; 3];

fn bump(pose: &Pose) -> Bump {
    let sector = std::f32::consts::TAU / 12.0;
    [
        (pose.x / 0.05).floor() as i32,
        (pose.y / 0.05).floor() as i32,
        (pose.yaw / sector).round().rem_euclid(12.0) as i32,
    ]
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
    votes: LabelVotes,
    /// Goal landmarks nearest a look-alike's text by a margin that close views have yet to
    /// outweigh (`nav/check.rs`): neither verified nor given up on, and accepted once they do.
    undecided: Vec<u64>,
    /// Text features of the categories the detector named, for the feature check.
    texts: std::collections::HashMap<String, Vec<f32>>,
    since_plan: u32,
    excluded: Vec<[f32; 2]>,
    /// What forward steps collided with: where, since which step, for how many steps.
    blocked: Vec<Block>,
    /// Poses and headings a forward step collided from: not stepped forward from again.
    bumps: std::collections::HashSet<Bump>,
    /// Turns in a row.
    turns: u32,
    /// Goal landmarks not verified that the fallback went close to.
    revisited: Vec<u64>,
    state: AgentState,
    /// The subgoal is the fallback's, not the explorer's.
    revisiting: bool,
    visited: Vec<[f32; 2]>,
    /// Subgoals visited so far (for pictures).
    pub subgoals: Vec<[f32; 2]>,
    /// Each choice the explorer made among reachable frontiers, beside the nearest one (what
    /// nearest-frontier exploration would have chosen), for the evaluation to judge.
    pub decisions: Vec<Decision>,
    step: u64,
    timings: Timings,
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
            votes: LabelVotes::default(),
            undecided: vec![],
            texts: Default::default(),
            since_plan: 0,
            excluded: vec![],
            blocked: vec![],
            bumps: Default::default(),
            turns: 0,
            revisited: vec![],
            state: AgentState::default(),
            revisiting: false,
            visited: vec![],
            subgoals: vec![],
            decisions: vec![],
            step: 0,
            timings: Timings::default(),
        }
    }

    fn grid(&self) -> PlanGrid {
        let mut g = PlanGrid::around(&self.memory.voxels, &self.config.grid, &self.visited);
        let now = self.step;
        let points: Vec<[f32; 2]> = self
            .blocked
            .iter()
            .filter(|b| now - b.at < b.steps)
            .flat_map(|b| std::iter::once(b.point).chain(b.wide.into_iter().flatten()))
            .collect();
        g.block(&points);
        g
    }

    /// The verified goal landmark: the one verified before while the memory keeps it with
    /// `keep_confidence` or more, else the nearest that passes verification now.
    ///
    /// An undecided one (`nav/check.rs`) is a target only within the close range, to be seen
    /// from other sides of it: from one side a detector's label is one look however long the
    /// robot stands there, and the oracle stood beside a tv for 370 steps so.
    fn target(&mut self, pose: &Pose) -> Option<Landmark> {
        let landmarks = &self.memory.landmarks.landmarks;
        let keep = self.config.keep_confidence;
        let close = |l: &Landmark| l.surface_distance(pose.x, pose.y) <= self.config.confirm_range;
        let undecided = |l: &Landmark| self.undecided.contains(&l.id);
        if let Some(l) = self.verified.and_then(|id| {
            landmarks.iter().find(|l| {
                l.id == id
                    && l.confidence >= keep
                    && !self.is_rejected(id)
                    && (!undecided(l) || close(l))
            })
        }) {
            return Some(l.clone());
        }
        let l = landmarks
            .iter()
            .filter(|l| self.verifies(l) || (undecided(l) && close(l) && self.may_verify(l)))
            .min_by(|a, b| {
                a.surface_distance(pose.x, pose.y)
                    .total_cmp(&b.surface_distance(pose.x, pose.y))
            })
            .cloned();
        self.verified = l.as_ref().map(|l| l.id);
        l
    }

    fn verifies(&self, l: &Landmark) -> bool {
        self.may_verify(l) && !self.undecided.contains(&l.id)
    }

    /// Verified but for the feature check's verdict.
    fn may_verify(&self, l: &Landmark) -> bool {
        same_category(&l.category, &self.goal)
            && l.confidence >= self.config.verify_confidence
            && l.observations >= self.config.verify_observations
            && !self.is_rejected(l.id)
    }

    fn is_rejected(&self, id: u64) -> bool {
        self.state.rejected.iter().any(|r| r.id == id)
    }

    /// The feature check of `l` (`nav/check.rs`), against the goal, its look-alikes and the
    /// categories the detector has named.
    fn check(&mut self, l: &Landmark) -> Result<Check, NavError> {
        let named = self.memory.landmarks.landmarks.iter().map(|o| &*o.category);
        let vocabulary: Vec<String> = look_alikes(&self.goal)
            .into_iter()
            .chain(named)
            .map(str::to_string)
            .collect();
        for c in vocabulary {
            if !self.texts.contains_key(&c) {
                let t = self.perception.service.text_feature(&c)?;
                self.texts.insert(c, t);
            }
        }
        let vocabulary = self.texts.iter().map(|(c, t)| (c.as_str(), t.as_slice()));
        Ok(Check::of(
            &l.feature,
            &self.goal,
            &self.goal_feature,
            vocabulary,
        ))
    }

    /// The look-alike rule of the config.
    fn rule(&self) -> LookAlikeRule {
        let c = &self.config;
        LookAlikeRule {
            min: c.check_similarity,
            margin: c.look_alike_margin,
            votes: c.look_alike_votes,
            per_vote: c.look_alike_per_vote,
        }
    }

    /// The feature check's verdict on `l` with its close votes now.
    fn verdict(&mut self, l: &Landmark) -> Result<(Check, Verdict), NavError> {
        let check = self.check(l)?;
        let v = check.verdict(&self.goal, self.votes.tally(l.id).close_sides, &self.rule());
        Ok((check, v))
    }

    /// Gives up on goal landmarks that the votes contradict or whose features are not the
    /// goal's, and takes up again those rejected by votes that new viewpoints outvote, or by
    /// their features that close views outweigh (`nav/check.rs`).
    fn reject(&mut self) -> Result<(), NavError> {
        let goal_landmarks: Vec<Landmark> = self
            .memory
            .landmarks
            .landmarks
            .iter()
            .filter(|l| same_category(&l.category, &self.goal))
            .cloned()
            .collect();
        self.undecided.clear();
        for l in goal_landmarks {
            let votes = self.votes.tally(l.id);
            let (check, verdict) = self.verdict(&l)?;
            if verdict == Verdict::Undecided && l.observations >= self.config.verify_observations {
                self.undecided.push(l.id);
            }
            if let Some(i) = self.state.rejected.iter().position(|r| r.id == l.id) {
                let r = &mut self.state.rejected[i];
                let outvoted = match r.why {
                    Rejection::Votes => votes.goal >= votes.other + 2,
                    Rejection::Features => verdict != Verdict::NotGoal && !votes.contradicted(),
                };
                if outvoted {
                    self.state.rejected.remove(i);
                } else {
                    r.votes = votes;
                    (r.similarity, r.nearest) = (check.similarity, check.nearest);
                }
                continue;
            }
            let why = if votes.contradicted() {
                Rejection::Votes
            } else if l.observations >= self.config.verify_observations
                && verdict == Verdict::NotGoal
            {
                Rejection::Features
            } else {
                continue;
            };
            self.state.rejected.push(Rejected {
                id: l.id,
                at: [l.centroid[0], l.centroid[1]],
                why,
                votes,
                similarity: check.similarity,
                nearest: check.nearest,
            });
        }
        Ok(())
    }

    /// Passable cells from which to see `l` within the stop radius, nearest the robot first,
    /// none given up on before.
    fn approaches(&self, grid: &PlanGrid, l: &Landmark, pose: &Pose) -> Vec<[f32; 2]> {
        let eye = self.config.eye_height;
        let mut out: Vec<([f32; 2], f32)> = (0..grid.w * grid.h)
            .filter(|&i| grid.passable(i))
            .map(|i| grid.centre(i))
            .filter(|p| {
                // The extent bounds the surface distance from below and costs no scan of the
                // surface points: it rules out most cells of the grid first.
                let reach = self.config.stop_radius - 0.1;
                l.extent_distance(p[0], p[1]) <= reach
                    && (0.2..=reach).contains(&l.surface_distance(p[0], p[1]))
                    && !self.is_excluded(*p)
            })
            .map(|p| (p, (p[0] - pose.x).hypot(p[1] - pose.y)))
            .collect();
        out.sort_by(|a, b| a.1.total_cmp(&b.1));
        out.into_iter()
            .map(|(p, _)| p)
            .filter(|p| self.sees(l, [p[0], p[1], eye]))
            .take(5)
            .collect()
    }

    fn is_excluded(&self, p: [f32; 2]) -> bool {
        self.excluded
            .iter()
            .any(|e| (e[0] - p[0]).hypot(e[1] - p[1]) < 0.3)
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
        detections
            .iter()
            .any(|d| same_category(&d.category, &l.category) && votes::at(d, l))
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

    /// The controller's action along `path`. Stuck (on the way to a subgoal or to a goal's
    /// viewpoint alike), the path's end is given up; a forward step that collided from this
    /// pose and heading before is not tried again: its point is blocked afresh and the path
    /// re-planned.
    fn drive(&mut self, grid: &PlanGrid, pose: &Pose, path: &[[f32; 2]]) -> Action {
        let c = &self.controller;
        let path = grid.in_line([pose.x, pose.y], path, 0.5 * c.forward, c.lookahead);
        let a = self.controller.next_action(pose, path);
        if self.controller.stuck() {
            self.excluded.extend(path.last());
            if let Some(s) = self.subgoal.take() {
                self.excluded.push(s);
            }
            self.controller = PathFollower::default();
            return Action::TurnLeft;
        }
        if a == Action::Forward && self.bumps.contains(&bump(pose)) {
            self.block_ahead(pose, false);
            return Action::TurnLeft;
        }
        if a == Action::Forward
            && self.turns < 2
            && self.clearance(grid, pose, 0.0) <= self.config.grid.radius
        {
            // The step would end too near an obstacle (the robot steps straight, the path may
            // bend): turn to the side with the clearer step, twice at most, since the path
            // may need the step.
            let turn = self.controller.turn;
            return if self.clearance(grid, pose, turn) >= self.clearance(grid, pose, -turn) {
                Action::TurnLeft
            } else {
                Action::TurnRight
            };
        }
        a
    }

    /// The clearance (m) the map shows where a forward step at `yaw + turn` would end.
    fn clearance(&self, grid: &PlanGrid, pose: &Pose, turn: f32) -> f32 {
        let (f, yaw) = (self.controller.forward, pose.yaw + turn);
        let at = [pose.x + f * yaw.cos(), pose.y + f * yaw.sin()];
        grid.index(at).map_or(0.0, |i| grid.clearance[i])
    }

    /// Blocks what is ahead of `pose`: after a collision that comes back within half a metre
    /// of an earlier one, the robot's width for twice as long as that one; after a first, its
    /// point; for a step known to collide, its point unless it is blocked already. (A first
    /// collision blocking the width can close the only way out of a tight start.)
    fn block_ahead(&mut self, pose: &Pose, collided: bool) {
        let c = self.controller.collided(pose);
        let near = |b: &&Block, d: f32| (b.point[0] - c[0]).hypot(b.point[1] - c[1]) < d;
        let now = self.step;
        let r = self.config.grid.radius;
        let (s, k) = (-pose.yaw.sin() * r, pose.yaw.cos() * r);
        let width = [[c[0] - s, c[1] - k], [c[0] + s, c[1] + k]];
        let (steps, wide) = match self.blocked.iter().rev().find(|b| near(b, 0.5)) {
            Some(b) if collided => (b.steps.saturating_mul(2), Some(width)),
            Some(b) if near(&b, 0.1) && now - b.at < b.steps => return,
            _ => (self.config.blocked_steps, None),
        };
        self.blocked.push(Block {
            point: c,
            wide,
            at: now,
            steps,
        });
        self.since_plan = self.config.replan_every;
    }

    /// Goes along a path planned to `to`; None when `to` cannot be reached (it is excluded).
    fn go(&mut self, grid: &PlanGrid, pose: &Pose, to: [f32; 2]) -> Option<Action> {
        let path = self.plan(grid, pose, to)?;
        Some(self.drive(grid, pose, &path))
    }

    /// The agent's state after its latest step.
    pub fn state(&self) -> &AgentState {
        &self.state
    }

    /// The label votes of landmark `id` so far.
    pub fn tally(&self, id: u64) -> Tally {
        self.votes.tally(id)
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
        self.votes.clear();
        self.undecided.clear();
        self.texts.clear();
        self.since_plan = 0;
        self.excluded.clear();
        self.blocked.clear();
        self.bumps.clear();
        self.turns = 0;
        self.revisited.clear();
        self.state = AgentState::default();
        self.revisiting = false;
        self.explorer.reset();
        self.visited.clear();
        self.subgoals.clear();
        self.decisions.clear();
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
        let (mode, action) = self.decide(obs)?;
        self.state.mode = mode;
        match action {
            Action::Forward => self.turns = 0,
            Action::TurnLeft | Action::TurnRight => self.turns += 1,
            Action::Stop => {}
        }
        Ok(action)
    }

    fn decide(&mut self, obs: &Observation) -> Result<(Mode, Action), NavError> {
        let pose = obs.pose;
        self.step += 1;
        let (explorer, goal_feature) = (&mut self.explorer, &self.goal_feature);
        let max_range = self.perception.max_range;
        let detections = self.perception.update_with(
            &mut self.memory,
            obs,
            self.step,
            &mut self.timings,
            |views| explorer.observe(views, &obs.robot_to_world, goal_feature, max_range),
        )?;
        if obs.collided {
            self.bumps.insert(bump(&pose));
            self.block_ahead(&pose, true);
        }
        self.visited.push([pose.x, pose.y]);
        self.votes.record(
            &pose,
            &self.memory.landmarks.landmarks,
            &detections,
            &self.goal,
            self.config.confirm_range,
        );
        self.reject()?;
        if self.explorer.needs_history()
            && self.step % u64::from(self.config.history_every.max(1)) == 1
        {
            let t = Instant::now();
            let mut step = map_tokens(&self.memory.voxels, self.history.token_size);
            if self.history.policy.needs_frontier() {
                // As the recordings' reader has it (`MapConfig::frontier`): the grid without
                // the blocks of collisions.
                let c = &self.config;
                step.frontier = map_frontier(
                    &self.memory.voxels,
                    &self.visited,
                    &c.grid,
                    c.min_frontier_cells,
                )
                .cells;
            }
            self.history.push(step);
            self.timings.memory_ms += t.elapsed().as_secs_f64() * 1e3;
        }
        let t = Instant::now();
        let grid = self.grid();
        self.timings.planner_ms += t.elapsed().as_secs_f64() * 1e3;

        // Turning on one spot for a full turn and more: give the spot up, as a viewpoint of
        // the goal and as a subgoal, so the robot moves.
        if self.turns >= self.config.turn_limit {
            self.excluded.push([pose.x, pose.y]);
            self.excluded.extend(self.subgoal.take());
            (self.turns, self.since_plan) = (0, self.config.replan_every);
        }

        // Verification: go to a verified goal landmark; STOP only with it in view and near.
        let target = self.target(&pose);
        self.state.verified.clone_from(&target);
        self.state.votes = target.as_ref().map(|l| self.votes.tally(l.id));
        if let Some(l) = target {
            let d = l.surface_distance(pose.x, pose.y);
            let seen = self.in_view(&detections, &l);
            if d <= self.config.stop_radius {
                // STOP on what is verified now, not on what was, with the goal's label from
                // two close viewpoints. Seen from one only (where a confusion would persist),
                // or near but not seen (a miss persists from where it was made too, and
                // turning on the spot shows the same): look from another.
                let confirmed = seen
                    && l.confidence >= self.config.verify_confidence
                    && self.votes.tally(l.id).close >= self.config.verify_observations as usize
                    && self.verdict(&l)?.1 == Verdict::Goal;
                if confirmed {
                    return Ok((Mode::Stop, Action::Stop));
                }
                self.excluded.push([pose.x, pose.y]);
            } else if let Some(a) = self.final_approach(&grid, &pose, &l, seen, d) {
                return Ok((Mode::Approach, a));
            }
            for to in self.approaches(&grid, &l, &pose) {
                if let Some(a) = self.go(&grid, &pose, to) {
                    return Ok((Mode::Approach, a));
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
            let rejected: Vec<[f32; 2]> = self.state.rejected.iter().map(|r| r.at).collect();
            self.timings.planner_ms += t.elapsed().as_secs_f64() * 1e3;
            self.state.frontiers = found.iter().map(|f| f.target).collect();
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
                rejected: &rejected,
                config: &self.config,
                reach: Default::default(),
            };
            let explored = self.explorer.subgoal(&ctx)?;
            if let (Some(chosen), Some((nearest, _))) = (explored, ctx.reachable().first()) {
                let from_robot = |p: &[f32; 2]| (p[0] - pose.x).hypot(p[1] - pose.y);
                let asked_m = match self.explorer.asked() {
                    [] => ctx
                        .reachable()
                        .iter()
                        .take(super::explore::QUERIES)
                        .map(|(f, _)| from_robot(&f.target))
                        .collect(),
                    places => places.iter().map(from_robot).collect(),
                };
                let answered_m = self.explorer.answered().iter().map(from_robot).collect();
                self.decisions.push(Decision {
                    chosen,
                    nearest: nearest.target,
                    asked_m,
                    answered_m,
                });
            }
            let revisiting = self.revisiting && self.subgoal.is_some();
            self.subgoal = match explored {
                Some(s) => Some(s),
                // A place gone back to is kept until reached: its column is observed afresh on
                // the way, and choosing again would send the robot elsewhere each time.
                None if revisiting && !reached => self.subgoal,
                None => self.revisit(&grid, &pose),
            };
            self.revisiting = explored.is_none() && self.subgoal.is_some();
            self.since_plan = 0;
            if let Some(s) = self.subgoal {
                self.subgoals.push(s);
            }
        }
        self.state.subgoal = self.subgoal;
        let mode = if self.revisiting {
            Mode::Revisit
        } else {
            Mode::Explore
        };
        let Some(to) = self.subgoal else {
            // Nothing left to go to and no goal verified: look around (a missed detection may
            // come right, a new frontier open up); STOP only ever comes with the goal in view.
            return Ok((Mode::Look, Action::TurnLeft));
        };
        match self.go(&grid, &pose, to) {
            Some(a) => Ok((mode, a)),
            None => {
                self.subgoal = None;
                Ok((mode, Action::TurnLeft))
            }
        }
    }

    /// With the goal in view just beyond the stop radius: straight at its nearest point seen,
    /// while the step ahead is passable.
    fn final_approach(
        &mut self,
        grid: &PlanGrid,
        pose: &Pose,
        l: &Landmark,
        seen: bool,
        d: f32,
    ) -> Option<Action> {
        // Not from a spot given up on: there the step ahead was blocked, or the turns towards
        // the goal alternated with the path's (a full turn's worth, the turn limit).
        if !seen || d > self.config.stop_radius + 0.5 || self.is_excluded([pose.x, pose.y]) {
            return None;
        }
        let p = l.nearest_surface(pose.x, pose.y)?;
        let step = self.controller.forward;
        let (dx, dy) = ((p[0] - pose.x) / d, (p[1] - pose.y) / d);
        let ahead = [pose.x + step * dx, pose.y + step * dy];
        if !grid.index(ahead).is_some_and(|i| grid.passable(i)) {
            return None;
        }
        Some(self.drive(grid, pose, &[[pose.x, pose.y], p]))
    }

    /// Where to go with no frontier left: closer to a goal detection that is not verified
    /// (nearest first), then to the space seen only from afar.
    fn revisit(&mut self, grid: &PlanGrid, pose: &Pose) -> Option<[f32; 2]> {
        let mut pending: Vec<Landmark> = self
            .memory
            .landmarks
            .landmarks
            .iter()
            .filter(|l| {
                same_category(&l.category, &self.goal)
                    && !self.verifies(l)
                    && !self.is_rejected(l.id)
                    && !self.revisited.contains(&l.id)
            })
            .cloned()
            .collect();
        pending.sort_by(|a, b| {
            a.surface_distance(pose.x, pose.y)
                .total_cmp(&b.surface_distance(pose.x, pose.y))
        });
        for l in pending {
            let first = self.approaches(grid, &l, pose).into_iter().next();
            if first.is_none() || l.surface_distance(pose.x, pose.y) <= self.config.stop_radius {
                // Seen from near enough (or from nowhere known): going there again adds nothing.
                self.revisited.push(l.id);
                continue;
            }
            return first;
        }
        least_recently_observed(
            grid,
            &self.memory,
            &self.visited,
            &self.excluded,
            [pose.x, pose.y],
            self.config.revisit_distance,
        )
    }
}
