//! Planning over the memory, in parts behind small traits (as nav2 has them): a 2-D occupancy
//! grid from the voxel memory, inflation by the robot radius, a global planner (A* with a cost
//! that keeps away from walls), frontiers, and a controller that turns a path into the
//! simulator's discrete actions, with collision recovery and stuck detection.

mod astar;
mod controller;
mod frontier;
mod grid;

pub use astar::AStar;
pub use controller::{Controller, PathFollower};
pub use frontier::{frontiers, map_frontier, Frontier, MapFrontier};
pub use grid::{Cell, GridConfig, PlanGrid};

/// Finds a path over a grid.
pub trait GlobalPlanner {
    /// Cell centres from `from` to `to` (both world points), or None when `to` cannot be
    /// reached.
    fn plan(&self, grid: &PlanGrid, from: [f32; 2], to: [f32; 2]) -> Option<Vec<[f32; 2]>>;
}
