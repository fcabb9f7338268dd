//! The shortest walk in the agent's own actions (the expert's, `expert.rs`, and the episodes'
//! check that a goal can be reached): A* over the poses that forward steps and turns reach.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use super::goal::GoalMap;
use super::grid::NavGrid;
use super::motion::{forward_on, wrap, FORWARD, TURN_DEGREES};
use crate::robot::{Action, Pose};

/// The most poses one search expands before it gives up.
const MAX_EXPANDED: usize = 2_000_000;
/// The cells (m) by which a search merges poses, coarse first.
const MERGE_CELLS: [f32; 3] = [0.05, 0.01, 0.002];
/// What a turn costs against a forward step, in metres.
const TURN_COST: f32 = 0.01;

/// A walk: the pose before each action, and the action.
#[derive(Clone, Debug, Default)]
pub(super) struct Plan {
    pub steps: Vec<(Pose, Action)>,
    pub next: usize,
}

/// The agent's body as the search moves it: a forward step (m) and a turn (radians).
#[derive(Clone, Copy, Debug)]
pub(super) struct Body {
    pub forward: f32,
    pub turn: f32,
}

impl Default for Body {
    /// The simulator's default agent, which episodes are generated for.
    fn default() -> Self {
        Self {
            forward: FORWARD,
            turn: TURN_DEGREES.to_radians(),
        }
    }
}

/// The shortest walk from `start` to a success place of `goal`, ending in STOP; empty if the
/// agent's actions reach none. Poses merged by 5 cm cells can miss a way that only some offsets
/// in a cell fit through; finer cells then find it.
pub(super) fn shortest_walk(
    grid: &NavGrid,
    goal: &GoalMap,
    body: Body,
    start: Pose,
) -> Vec<(Pose, Action)> {
    MERGE_CELLS
        .iter()
        .map(|&cell| search(grid, goal, body, start, cell))
        .find(|s| !s.is_empty())
        .unwrap_or_default()
}

/// A* over the poses the body reaches, merged by `cell` (m) and heading.
fn search(
    grid: &NavGrid,
    goal: &GoalMap,
    body: Body,
    start: Pose,
    cell: f32,
) -> Vec<(Pose, Action)> {
    let turn = body.turn;
    let headings = (std::f32::consts::TAU / turn).round() as i64;
    // Poses are merged by cell and by heading, counted in turns from the start's.
    let key = |p: &Pose| {
        let k = ((p.yaw - start.yaw) / turn).round() as i64;
        let at = |v: f32| (v / cell).floor() as i64;
        (at(p.x), at(p.y), k.rem_euclid(headings.max(1)))
    };
    let h = |p: &Pose| goal.distance_at(grid, p.x, p.y);
    let mut poses = vec![start];
    let mut parent: Vec<Option<(usize, Action)>> = vec![None];
    let mut best: HashMap<(i64, i64, i64), f32> = HashMap::from([(key(&start), 0.0)]);
    let mut cost = vec![0.0f32];
    let mut open = BinaryHeap::from([Reverse((h(&start).to_bits(), 0usize))]);
    let mut expanded = 0;
    while let Some(Reverse((_, i))) = open.pop() {
        let (p, g) = (poses[i], cost[i]);
        if best.get(&key(&p)).is_some_and(|&b| b < g) {
            continue;
        }
        if h(&p) == 0.0 {
            return walk(&poses, &parent, i);
        }
        expanded += 1;
        if expanded > MAX_EXPANDED {
            break;
        }
        let turned = |by: f32| Pose {
            yaw: wrap(p.yaw + by),
            ..p
        };
        let moves = [
            (
                Action::Forward,
                forward_on(grid, &p, body.forward),
                body.forward,
            ),
            (Action::TurnLeft, Some(turned(turn)), TURN_COST),
            (Action::TurnRight, Some(turned(-turn)), TURN_COST),
        ];
        for (action, next, step) in moves {
            let Some(next) = next else { continue };
            let (gn, hn) = (g + step, h(&next));
            if !hn.is_finite() || best.get(&key(&next)).is_some_and(|&b| b <= gn) {
                continue;
            }
            best.insert(key(&next), gn);
            poses.push(next);
            parent.push(Some((i, action)));
            cost.push(gn);
            // Non-negative f32 order as their bit patterns do.
            open.push(Reverse(((gn + hn).to_bits(), poses.len() - 1)));
        }
    }
    vec![]
}

/// The walk to pose `end` through its parents, with STOP at the end.
fn walk(poses: &[Pose], parent: &[Option<(usize, Action)>], end: usize) -> Vec<(Pose, Action)> {
    let mut out = vec![(poses[end], Action::Stop)];
    let mut i = end;
    while let Some((from, action)) = parent[i] {
        out.push((poses[from], action));
        i = from;
    }
    out.reverse();
    out
}
