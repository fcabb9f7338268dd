//! The expert: a geodesic shortest-path follower. At each step it looks at the twelve headings
//! a few turns away and the place one forward step along each would reach; it turns towards,
//! or steps along, the heading whose place is nearest the goal by geodesic distance (a turn
//! costs 5 cm), and calls STOP on a success place.

use super::env::wrap;
use super::{Action, Pose, Simulator};

/// What the expert does next in `sim`'s current episode.
pub fn expert_action(sim: &Simulator) -> Action {
    let (Some(pose), Some(goal), Some(grid)) = (sim.pose(), sim.goal(), sim.grid()) else {
        return Action::Stop;
    };
    let here = goal.distance_at(grid, pose.x, pose.y);
    if here == 0.0 {
        return Action::Stop;
    }
    let turn = sim.config.turn_degrees.to_radians();
    let turns = (std::f32::consts::TAU / turn).round() as i32;
    let mut best: Option<(f32, i32)> = None;
    for k in -(turns / 2 - 1)..=turns / 2 {
        let heading = Pose {
            yaw: wrap(pose.yaw + k as f32 * turn),
            ..pose
        };
        let Some(next) = sim.forward_from(&heading) else {
            continue;
        };
        let d = goal.distance_at(grid, next.x, next.y);
        if !d.is_finite() {
            continue;
        }
        let score = d + 0.05 * k.abs() as f32;
        if best.is_none_or(|(s, _)| score < s) {
            best = Some((score, k));
        }
    }
    match best {
        Some((_, 0)) => Action::Forward,
        Some((_, k)) if k > 0 => Action::TurnLeft,
        Some(_) => Action::TurnRight,
        // No heading can take a step: turning would change nothing, so end the episode.
        None => Action::Stop,
    }
}
