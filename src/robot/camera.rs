//! A camera's frame as a robot's RGB-D camera, or a simulator, delivers it.

use nalgebra::Isometry3;

/// Pinhole intrinsics of one camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    pub width: usize,
    pub height: usize,
}

/// One camera's RGB-D frame.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraFrame {
    pub name: String,
    pub intrinsics: Intrinsics,
    /// Camera pose in the robot frame (OpenCV axes: x right, y down, z forward).
    pub camera_to_robot: Isometry3<f32>,
    /// `[height, width]` metres; 0 where nothing was measured.
    pub depth: Vec<f32>,
    /// `[height, width, 3]` RGB.
    pub rgb: Vec<u8>,
    /// `[height, width]` instance ids where the source has them (a simulator); 0 is none.
    pub instances: Option<Vec<u32>>,
}
