//! The BSC-Nav-style baseline (Ruan et al., 2025): candidate places for the goal retrieved from
//! the memory (its landmarks of the goal's category, then landmarks and voxels whose features
//! are like the goal's text feature, clustered), visited best-first; then the nearest frontier
//! once every candidate has been visited. The same candidates, with the same visiting rule,
//! are one side of GLaM Nav's choice (`nav/expert.rs`).
//!
//! Kept from the paper: retrieval from a landmark memory and a voxel memory of features, and
//! visiting the retrieved places in order of score. Left out: its multimodal LLM verification
//! and its imagined views of the goal (verification is the agent's, shared with every
//! explorer), and place recognition over a long-term memory (the memory here is the episode's
//! own, unless one is resumed).

use crate::memory::{Candidate, Retrieval};
use crate::planner::GlobalPlanner;

use super::explore::{path_length, ExploreContext, Explorer, NearestFrontier};
use super::NavError;

/// A candidate counts as visited once the robot came this near it (m).
const VISITED: f32 = 1.0;

/// A candidate the planner reaches now.
#[derive(Clone, Debug, PartialEq)]
pub struct Reached {
    /// Where it is (world x, y).
    pub at: [f32; 2],
    /// The passable cell nearest it that the planner reaches: the subgoal.
    pub cell: [f32; 2],
    pub score: f32,
    /// The planned path's length to the cell (m).
    pub path: f32,
}

/// The goal's retrieved candidates and which of them were gone to.
#[derive(Default)]
pub struct Candidates {
    pub retrieval: Retrieval,
    /// Candidates gone to, and the one being gone to.
    visited: Vec<[f32; 2]>,
    current: Option<[f32; 2]>,
}

impl Candidates {
    pub fn reset(&mut self) {
        self.visited.clear();
        self.current = None;
    }

    /// The memory's candidates for the goal now, best first; the one gone to counts as
    /// visited if the robot came near it.
    pub fn retrieve(&mut self, ctx: &ExploreContext) -> Vec<Candidate> {
        let here = [ctx.pose.x, ctx.pose.y];
        if let Some(c) = self.current.take() {
            if near(c, here) {
                self.visited.push(c);
            }
        }
        ctx.memory
            .candidates(ctx.goal, Some(ctx.goal_feature), self.retrieval)
    }

    /// The first of `candidates` from `from` on that is not visited, given up on or here, and
    /// that the planner reaches, with its index; one the robot stands at counts as visited.
    pub fn next_reached(
        &mut self,
        ctx: &ExploreContext,
        candidates: &[Candidate],
        from: usize,
    ) -> Option<(usize, Reached)> {
        let here = [ctx.pose.x, ctx.pose.y];
        for (i, c) in candidates.iter().enumerate().skip(from) {
            let at = [c.position[0], c.position[1]];
            if self.visited.iter().any(|v| near(*v, at))
                || ctx.excluded.iter().any(|e| near(*e, at))
                || ctx.rejected.iter().any(|r| near(*r, at))
            {
                continue;
            }
            if near(at, here) {
                self.visited.push(at);
                continue;
            }
            let mut cells: Vec<([f32; 2], f32)> = (0..ctx.grid.w * ctx.grid.h)
                .filter(|&i| ctx.grid.passable(i))
                .map(|i| ctx.grid.centre(i))
                .map(|p| (p, (p[0] - at[0]).hypot(p[1] - at[1])))
                .filter(|&(_, d)| d < VISITED)
                .collect();
            cells.sort_by(|a, b| a.1.total_cmp(&b.1));
            // Unreachable now (from what is known) is skipped, not given up: it may open up.
            let found = cells.iter().take(5).find_map(|&(p, _)| {
                let path = ctx.planner.plan(ctx.grid, here, p)?;
                Some((p, path_length(&path)))
            });
            if let Some((cell, path)) = found {
                let reached = Reached {
                    at,
                    cell,
                    score: c.score,
                    path,
                };
                return Some((i, reached));
            }
        }
        None
    }

    /// Every candidate [`Candidates::next_reached`] gives, in order.
    pub fn all_reached(&mut self, ctx: &ExploreContext) -> Vec<Reached> {
        let candidates = self.retrieve(ctx);
        let mut out = vec![];
        let mut from = 0;
        while let Some((i, r)) = self.next_reached(ctx, &candidates, from) {
            out.push(r);
            from = i + 1;
        }
        out
    }

    /// The robot goes to the candidate at `at`.
    pub fn going_to(&mut self, at: [f32; 2]) {
        self.current = Some(at);
    }
}

fn near(a: [f32; 2], b: [f32; 2]) -> bool {
    (a[0] - b[0]).hypot(a[1] - b[1]) < VISITED
}

/// The baseline: candidates best-first, then the nearest frontier.
#[derive(Default)]
pub struct RetrievalExplorer {
    pub candidates: Candidates,
}

impl Explorer for RetrievalExplorer {
    fn name(&self) -> String {
        "retrieval".into()
    }

    fn reset(&mut self) {
        self.candidates.reset();
    }

    fn subgoal(&mut self, ctx: &ExploreContext) -> Result<Option<[f32; 2]>, NavError> {
        let candidates = self.candidates.retrieve(ctx);
        if let Some((_, r)) = self.candidates.next_reached(ctx, &candidates, 0) {
            self.candidates.going_to(r.at);
            return Ok(Some(r.cell));
        }
        NearestFrontier.subgoal(ctx)
    }
}
