//! What the agent gets after a reset and after each action, and the environment that gives it.

use nalgebra::Isometry3;

use super::{Action, CameraFrame, Pose};

/// One detection in one view, as an object detector gives it.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewDetection {
    pub view: usize,
    pub category: String,
    /// Row-major pixel indices of the mask.
    pub pixels: Vec<u32>,
    pub confidence: f32,
    /// The object it is of (None for a false detection); for evaluation, not for agents.
    pub instance: Option<u32>,
}

#[derive(Clone, Debug)]
pub struct Observation {
    pub step: u32,
    pub pose: Pose,
    pub robot_to_world: Isometry3<f32>,
    /// Front, left, back, right (empty when the source does not render).
    pub frames: Vec<CameraFrame>,
    pub detections: Vec<ViewDetection>,
    /// The last action was a blocked forward.
    pub collided: bool,
    /// The episode is over (STOP, or the budget is spent).
    pub done: bool,
}

/// An ObjectNav environment: the built-in simulator, or an adapter for a robot or another
/// simulator. What an episode is, and what can go wrong, are the environment's own.
pub trait Environment {
    type Episode;
    type Error: std::error::Error;
    fn reset(&mut self, episode: &Self::Episode) -> Result<Observation, Self::Error>;
    fn step(&mut self, action: Action) -> Result<Observation, Self::Error>;
}
