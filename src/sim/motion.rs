//! The agent's motion on the navigation grid: a step forward that stops where the disc would
//! touch, and headings wrapped to (-pi, pi].

use super::grid::{NavGrid, CELL};
use crate::robot::Pose;

/// The default agent's forward step (m) and turn (degrees): Habitat's.
pub const FORWARD: f32 = 0.25;
pub const TURN_DEGREES: f32 = 30.0;

/// Where a forward step of `f` metres from `pose` ends on `grid`, or None if it is blocked: the
/// agent's centre must stay on free cells at every 5 cm of the way.
pub(super) fn forward_on(grid: &NavGrid, pose: &Pose, f: f32) -> Option<Pose> {
    let n = (f / CELL).ceil() as usize;
    let (c, s) = (pose.yaw.cos(), pose.yaw.sin());
    (1..=n)
        .all(|i| {
            let t = f * i as f32 / n as f32;
            grid.is_free(pose.x + t * c, pose.y + t * s)
        })
        .then_some(Pose {
            x: pose.x + f * c,
            y: pose.y + f * s,
            yaw: pose.yaw,
        })
}

/// An angle in (-pi, pi].
pub(crate) fn wrap(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f32::consts::PI {
        r - t
    } else {
        r
    }
}
