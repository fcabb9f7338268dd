//! The four cameras (front, left, back, right) and their frames: ray casts of the scene giving
//! depth (metres along the optical axis, as an RGB-D camera measures it), instance ids and a
//! shaded RGB image.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::picture::colour;
use crate::robot::{CameraFrame, Intrinsics, Pose};

use super::scene::{CEILING, FLOOR, ROOM_SURFACES, WALL};
use super::Scene;

pub const VIEW_NAMES: [&str; 4] = ["front", "left", "back", "right"];

/// The cameras on the robot.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rig {
    pub width: usize,
    pub height: usize,
    /// Horizontal field of view (degrees).
    pub hfov: f32,
    /// Camera height above the floor (m).
    pub camera_height: f32,
    /// Depth beyond this is not measured (0 in the depth image).
    pub max_depth: f32,
}

impl Default for Rig {
    fn default() -> Self {
        Self {
            width: 128,
            height: 128,
            hfov: 90.0,
            camera_height: 0.88,
            max_depth: 10.0,
        }
    }
}

impl Rig {
    pub fn intrinsics(&self) -> Intrinsics {
        let fx = (self.width as f32 / 2.0) / (self.hfov.to_radians() / 2.0).tan();
        Intrinsics {
            fx,
            fy: fx,
            cx: (self.width as f32 - 1.0) / 2.0,
            cy: (self.height as f32 - 1.0) / 2.0,
            width: self.width,
            height: self.height,
        }
    }

    /// Camera `view`'s pose on the robot: turned by 0, 90, 180, 270 degrees to the left, with
    /// OpenCV axes (z forward, x right, y down) and the robot's x forward, y left, z up.
    pub fn camera_to_robot(&self, view: usize) -> Isometry3<f32> {
        let axes = Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
        let forward = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(axes));
        let yaw = view as f32 * std::f32::consts::FRAC_PI_2;
        Isometry3::from_parts(
            Translation3::new(0.0, 0.0, self.camera_height),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * forward,
        )
    }

    /// The four frames seen from `pose`.
    pub fn render(&self, scene: &Scene, pose: &Pose) -> Vec<CameraFrame> {
        (0..4).map(|v| self.render_view(scene, pose, v)).collect()
    }

    fn render_view(&self, scene: &Scene, pose: &Pose, view: usize) -> CameraFrame {
        let k = self.intrinsics();
        let cam = self.camera_to_robot(view);
        let to_world = pose.robot_to_world() * cam;
        let r = to_world.rotation.to_rotation_matrix();
        let m = r.matrix();
        let o = to_world.translation.vector;
        let o = [o.x, o.y, o.z];
        let n = self.width * self.height;
        let (mut depth, mut rgb, mut ids) = (vec![0.0; n], vec![0u8; n * 3], vec![0u32; n]);
        for v in 0..self.height {
            let y = (v as f32 - k.cy) / k.fy;
            for u in 0..self.width {
                let x = (u as f32 - k.cx) / k.fx;
                // A ray with camera z = 1, so its t is the depth.
                let d = [0, 1, 2].map(|i| m[(i, 0)] * x + m[(i, 1)] * y + m[(i, 2)]);
                let i = v * self.width + u;
                let Some(hit) = scene.cast(o, d, self.max_depth) else {
                    continue;
                };
                depth[i] = hit.t;
                ids[i] = hit.id;
                let base = match hit.id {
                    FLOOR => [190, 170, 140],
                    CEILING => [235, 235, 235],
                    WALL => [200, 200, 195],
                    // A room's surfaces: its type's colour, pale.
                    id if id >= ROOM_SURFACES => {
                        colour(scene.class_of(id)).map(|c| ((u16::from(c) + 3 * 215) / 4) as u8)
                    }
                    id => colour(scene.class_of(id)),
                };
                // Faces shade by their axis, and everything darkens with distance.
                let shade = [0.85, 0.7, 1.0][hit.axis] * (1.0 - 0.04 * hit.t).max(0.5);
                for c in 0..3 {
                    rgb[i * 3 + c] = (f32::from(base[c]) * shade) as u8;
                }
            }
        }
        CameraFrame {
            name: VIEW_NAMES[view].to_string(),
            intrinsics: k,
            camera_to_robot: cam,
            depth,
            rgb,
            instances: Some(ids),
        }
    }
}
