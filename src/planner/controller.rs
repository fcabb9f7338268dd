//! Turning a path into discrete actions: turn towards the first path point beyond a lookahead
//! distance while the heading is off by more than the tolerance, else step forward. After a
//! collision the cell ahead is reported so the grid can block it and the path be re-planned;
//! a robot that has not moved for a while is stuck.

use std::collections::VecDeque;

use crate::robot::{Action, Pose};

/// Follows a path with the simulator's actions.
pub trait Controller {
    /// The next action towards the end of `path` from `pose`.
    fn next_action(&mut self, pose: &Pose, path: &[[f32; 2]]) -> Action;
    /// Tells the controller the last action was a blocked forward; returns the point ahead that
    /// blocked it.
    fn collided(&mut self, pose: &Pose) -> [f32; 2];
    /// Whether the robot has barely moved over the recent steps.
    fn stuck(&self) -> bool;
}

#[derive(Clone, Debug)]
pub struct PathFollower {
    pub lookahead: f32,
    /// Heading error (radians) beyond which the robot turns.
    pub tolerance: f32,
    pub turn: f32,
    pub forward: f32,
    recent: VecDeque<[f32; 2]>,
    pub stuck_steps: usize,
}

impl Default for PathFollower {
    fn default() -> Self {
        Self {
            lookahead: 0.4,
            tolerance: 20f32.to_radians(),
            turn: 30f32.to_radians(),
            forward: 0.25,
            recent: VecDeque::new(),
            stuck_steps: 24,
        }
    }
}

impl Controller for PathFollower {
    fn next_action(&mut self, pose: &Pose, path: &[[f32; 2]]) -> Action {
        self.recent.push_back([pose.x, pose.y]);
        if self.recent.len() > self.stuck_steps {
            self.recent.pop_front();
        }
        let Some(last) = path.last() else {
            return Action::TurnLeft;
        };
        let d = |p: &[f32; 2]| (p[0] - pose.x).hypot(p[1] - pose.y);
        let target = path.iter().find(|p| d(p) >= self.lookahead).unwrap_or(last);
        if d(target) < 0.5 * self.forward {
            return Action::TurnLeft;
        }
        let want = (target[1] - pose.y).atan2(target[0] - pose.x);
        let err = crate::sim::wrap(want - pose.yaw);
        if err.abs() <= self.tolerance.max(self.turn / 2.0 + 1e-3) {
            Action::Forward
        } else if err > 0.0 {
            Action::TurnLeft
        } else {
            Action::TurnRight
        }
    }

    fn collided(&mut self, pose: &Pose) -> [f32; 2] {
        // Beyond the robot's own cell once inflated by its radius: a block on the robot's own
        // cell would close every way out.
        let a = 1.5 * self.forward;
        [pose.x + a * pose.yaw.cos(), pose.y + a * pose.yaw.sin()]
    }

    fn stuck(&self) -> bool {
        self.recent.len() == self.stuck_steps
            && self.recent.iter().all(|p| {
                let q = self.recent[0];
                (p[0] - q[0]).hypot(p[1] - q[1]) < 0.3
            })
    }
}
