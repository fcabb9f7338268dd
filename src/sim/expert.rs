//! The expert: a shortest path in the agent's own actions. From the current pose it searches
//! (A*) over the poses that forward steps and turns reach, with the simulator's own arithmetic,
//! for the shortest walk to a success place; a turn costs 1 cm, so among walks of one length it
//! takes the one with the fewest turns. Poses are merged by 5 cm cell and heading (by finer cells
//! where that finds no walk). The heuristic
//! is the geodesic distance to the goal, so the search runs along the geodesic path and the walk
//! it finds is that path pulled taut into the headings the agent can take. The plan is followed
//! step by step (it cannot oscillate: it is one walk, computed once) and made anew only if the
//! pose ever differs from the plan's; the expert calls STOP on the success place it ends on.
//! Episodes are generated only where such a walk exists, so the expert cannot fail.

use super::walk::{shortest_walk, Body, Plan};
use super::{SimConfig, Simulator};
use crate::robot::{Action, Pose};

/// The body of `c`'s agent.
fn body(c: &SimConfig) -> Body {
    Body {
        forward: c.forward,
        turn: c.turn_degrees.to_radians(),
    }
}

/// What the expert does next in `sim`'s current episode.
pub fn expert_action(sim: &Simulator) -> Action {
    let (Some(pose), Some(goal), Some(grid)) = (sim.pose(), sim.goal(), sim.grid()) else {
        return Action::Stop;
    };
    let body = body(&sim.config);
    let mut plan = sim.expert_plan();
    if plan.steps.get(plan.next).is_none_or(|(p, _)| *p != pose) {
        *plan = Plan {
            steps: shortest_walk(grid, goal, body, pose),
            next: 0,
        };
    }
    match plan.steps.get(plan.next) {
        Some(&(_, action)) => {
            plan.next += 1;
            action
        }
        // No walk reaches the goal: the episode ends here.
        None => Action::Stop,
    }
}

/// The poses the expert's shortest walk from `sim`'s current pose reaches after each of its
/// next `horizon` actions, the last held from its STOP on; empty when no walk reaches the goal.
/// These label a state the expert did not visit (DAgger: an agent's own trajectory with the
/// expert's waypoints).
pub fn expert_walk(sim: &Simulator, horizon: usize) -> Vec<Pose> {
    let (Some(pose), Some(goal), Some(grid)) = (sim.pose(), sim.goal(), sim.grid()) else {
        return vec![];
    };
    let body = body(&sim.config);
    let walk = shortest_walk(grid, goal, body, pose);
    let Some(&(end, _)) = walk.last() else {
        return vec![];
    };
    (1..=horizon)
        .map(|k| walk.get(k).map_or(end, |&(p, _)| p))
        .collect()
}
