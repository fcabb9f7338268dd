//! The robot interface: what a robot, or a simulator standing in for one, gives the agent
//! (poses, camera frames, detections, per-pixel features) and takes from it (actions). The
//! perception, memory, planner and agent depend on this module, the simulator implements it,
//! and it depends on none of them.

mod camera;
mod environment;
mod features;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

pub use camera::{CameraFrame, Intrinsics};
pub use environment::{Environment, Observation, ViewDetection};
pub use features::{FeatureError, FeatureMap, FeatureService, ProvidedFeatures};

/// The robot on the floor plane: x, y (m) and yaw (radians, counter-clockwise from +x).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pose {
    pub x: f32,
    pub y: f32,
    pub yaw: f32,
}

impl Pose {
    pub fn robot_to_world(&self) -> Isometry3<f32> {
        Isometry3::from_parts(
            Translation3::new(self.x, self.y, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw),
        )
    }
}

/// The agent's discrete actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    Forward,
    TurnLeft,
    TurnRight,
    Stop,
}
