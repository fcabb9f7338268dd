//! Pinhole back-projection of depth images into world points carrying per-pixel features.
//!
//! Camera frame as in OpenCV: x right, y down, z forward; pixel (u, v) at column u, row v sees
//! the point `((u - cx) z / fx, (v - cy) z / fy, z)` at depth z.

use nalgebra::{Isometry3, Point3};

use super::MemoryError;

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

/// One RGB-D view's depth and features, with where its camera sits on the robot.
pub struct DepthView<'a> {
    pub name: &'a str,
    pub intrinsics: Intrinsics,
    /// Camera pose in the robot frame.
    pub camera_to_robot: Isometry3<f32>,
    /// `[height, width]` metres; 0, NaN or beyond range is invalid.
    pub depth: &'a [f32],
    /// `[height, width, D_f]` per-pixel features.
    pub features: &'a [f32],
}

/// Points in the world frame with their features, and the camera centre they were seen from.
#[derive(Clone, Debug, Default)]
pub struct Cloud {
    pub points: Vec<[f32; 3]>,
    /// `[points, D_f]`.
    pub features: Vec<f32>,
    pub origins: Vec<[f32; 3]>,
    /// Pixels skipped for invalid depth.
    pub skipped: usize,
}

/// Back-projects every valid pixel of `view` into the world frame, given the robot's pose.
/// Depth that is 0, not finite, or beyond `max_range` is skipped and counted.
pub fn back_project(
    view: &DepthView,
    robot_to_world: &Isometry3<f32>,
    max_range: f32,
    d_f: usize,
    out: &mut Cloud,
) -> Result<(), MemoryError> {
    let Intrinsics {
        fx,
        fy,
        cx,
        cy,
        width,
        height,
    } = view.intrinsics;
    let err = |reason: String| MemoryError::View {
        view: view.name.to_string(),
        reason,
    };
    if view.depth.len() != width * height {
        return Err(err(format!(
            "depth has {} values, expected {width} x {height}",
            view.depth.len()
        )));
    }
    if view.features.len() != width * height * d_f {
        return Err(err(format!(
            "features have {} values, expected {width} x {height} x {d_f}",
            view.features.len()
        )));
    }
    if !(fx > 0.0 && fy > 0.0) {
        return Err(err(format!(
            "focal lengths must be positive, found fx = {fx}, fy = {fy}"
        )));
    }
    let cam_to_world = robot_to_world * view.camera_to_robot;
    let origin = cam_to_world.translation.vector;
    let origin = [origin.x, origin.y, origin.z];
    for v in 0..height {
        for u in 0..width {
            let i = v * width + u;
            let z = view.depth[i];
            if !(z.is_finite() && z > 0.0 && z <= max_range) {
                out.skipped += 1;
                continue;
            }
            let p =
                cam_to_world * Point3::new((u as f32 - cx) * z / fx, (v as f32 - cy) * z / fy, z);
            out.points.push([p.x, p.y, p.z]);
            out.features
                .extend_from_slice(&view.features[i * d_f..(i + 1) * d_f]);
            out.origins.push(origin);
        }
    }
    Ok(())
}
