//! The feature service: per-pixel visual features of a camera frame, and a goal text's feature in
//! the same space. A deployment plugs in its frozen visual-language encoder; the simulator
//! provides a synthetic one.

use nalgebra::Isometry3;

use super::{DepthView, Features, Intrinsics, MemoryError};

/// One camera's frame as a robot's RGB-D camera, or a simulator, delivers it.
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

/// A view's features as a service returns them (layout as [`Features`] says).
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureMap {
    pub stride: usize,
    pub d_f: usize,
    pub data: Vec<f32>,
}

impl CameraFrame {
    /// The frame's depth with `features`, for fusion into memory.
    pub fn depth_view<'a>(&'a self, features: &'a FeatureMap) -> DepthView<'a> {
        DepthView {
            name: &self.name,
            intrinsics: self.intrinsics,
            camera_to_robot: self.camera_to_robot,
            depth: &self.depth,
            features: Features {
                data: &features.data,
                stride: features.stride,
            },
        }
    }
}

/// Gives visual features of frames and text features of goals, in one space of `d_f` dims.
pub trait FeatureService {
    fn d_f(&self) -> usize;
    /// Per-pixel features of one frame.
    fn frame_features(&mut self, frame: &CameraFrame) -> Result<FeatureMap, MemoryError>;
    /// The feature of a goal description, comparable by cosine with frame features.
    fn text_feature(&mut self, text: &str) -> Result<Vec<f32>, MemoryError>;
}
