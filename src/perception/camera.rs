//! Pinhole back-projection of depth images into world points carrying per-pixel features.
//!
//! Camera frame as in OpenCV: x right, y down, z forward; pixel (u, v) at column u, row v sees
//! the point `((u - cx) / fx z, (v - cy) / fy z, z)` at depth z.

use nalgebra::{Isometry3, Point3};

use crate::robot::{CameraFrame, FeatureMap, Intrinsics};

/// A view that is not as its intrinsics say: the view's name and what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("view '{view}': {reason}")]
pub struct ViewError {
    pub view: String,
    pub reason: String,
}

/// Per-pixel features stored on a grid of `stride`-pixel cells: pixel (u, v) has the feature of
/// cell (u / stride, v / stride), `[ceil(height / stride), ceil(width / stride), D_f]`. A patch
/// encoder (a ViT with 14- or 16-pixel patches) gives its features this way; stride 1 is one
/// feature per pixel.
#[derive(Clone, Copy, Debug)]
pub struct Features<'a> {
    pub data: &'a [f32],
    pub stride: usize,
}

impl<'a> Features<'a> {
    pub fn per_pixel(data: &'a [f32]) -> Self {
        Self { data, stride: 1 }
    }
}

/// One RGB-D view's depth and features, with where its camera sits on the robot.
#[derive(Clone, Copy)]
pub struct DepthView<'a> {
    pub name: &'a str,
    pub intrinsics: Intrinsics,
    /// Camera pose in the robot frame.
    pub camera_to_robot: Isometry3<f32>,
    /// `[height, width]` metres; 0, NaN or beyond range is invalid.
    pub depth: &'a [f32],
    pub features: Features<'a>,
}

impl<'a> DepthView<'a> {
    /// A camera frame's depth with the features a service gave for it.
    pub fn of(frame: &'a CameraFrame, features: &'a FeatureMap) -> Self {
        Self {
            name: &frame.name,
            intrinsics: frame.intrinsics,
            camera_to_robot: frame.camera_to_robot,
            depth: &frame.depth,
            features: Features {
                data: &features.data,
                stride: features.stride,
            },
        }
    }
}

/// One row of a view in the world frame, by coordinate: pixel u sees `(x[u], y[u], z[u])`,
/// which is a measurement only where `valid[u]`.
pub(crate) struct Row {
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub z: Vec<f32>,
    pub valid: Vec<bool>,
}

/// Points in the world frame with their features, and the camera centre each was seen from.
#[derive(Clone, Debug, Default)]
pub struct Cloud {
    pub points: Vec<[f32; 3]>,
    /// `[points, D_f]`.
    pub features: Vec<f32>,
    pub origins: Vec<[f32; 3]>,
    /// Pixels skipped for invalid depth.
    pub skipped: usize,
}

impl DepthView<'_> {
    /// The camera centre in the world frame.
    pub fn origin(&self, robot_to_world: &Isometry3<f32>) -> [f32; 3] {
        let t = (robot_to_world * self.camera_to_robot).translation.vector;
        [t.x, t.y, t.z]
    }

    /// The world point pixel (u, v) sees, if its depth is valid within `max_range`.
    pub fn pixel_point(
        &self,
        u: usize,
        v: usize,
        robot_to_world: &Isometry3<f32>,
        max_range: f32,
    ) -> Option<[f32; 3]> {
        let k = &self.intrinsics;
        let z = *self.depth.get(v * k.width + u)?;
        if !(z.is_finite() && z > 0.0 && z <= max_range) {
            return None;
        }
        let c = Point3::new(
            (u as f32 - k.cx) / k.fx * z,
            (v as f32 - k.cy) / k.fy * z,
            z,
        );
        let p = robot_to_world * self.camera_to_robot * c;
        Some([p.x, p.y, p.z])
    }

    /// The feature of pixel (u, v).
    pub fn feature(&self, u: usize, v: usize, d_f: usize) -> &[f32] {
        let s = self.features.stride;
        let cell = (v / s) * self.intrinsics.width.div_ceil(s) + u / s;
        &self.features.data[cell * d_f..(cell + 1) * d_f]
    }

    /// Calls `visit(u, v, world point)` for every valid pixel in row-major order and returns how
    /// many were skipped: depth that is 0, not finite, or beyond `max_range`.
    #[inline(always)]
    pub fn for_each_point(
        &self,
        robot_to_world: &Isometry3<f32>,
        max_range: f32,
        d_f: usize,
        mut visit: impl FnMut(usize, usize, [f32; 3]),
    ) -> Result<usize, ViewError> {
        self.for_each_row(robot_to_world, max_range, d_f, |v, row| {
            for u in 0..row.valid.len() {
                if row.valid[u] {
                    visit(u, v, [row.x[u], row.y[u], row.z[u]]);
                }
            }
        })
    }

    /// Calls `visit(v, row)` for every row, back-projected whole (so that its arithmetic
    /// vectorises), and returns how many pixels were invalid: depth that is 0, not finite, or
    /// beyond `max_range`.
    #[inline(always)]
    pub(crate) fn for_each_row(
        &self,
        robot_to_world: &Isometry3<f32>,
        max_range: f32,
        d_f: usize,
        mut visit: impl FnMut(usize, &Row),
    ) -> Result<usize, ViewError> {
        self.check(d_f)?;
        let Intrinsics {
            fx,
            fy,
            cx,
            cy,
            width,
            height,
        } = self.intrinsics;
        let m = (robot_to_world * self.camera_to_robot).to_homogeneous();
        // The ray of each column and row at unit depth, so no division per pixel.
        let xs: Vec<f32> = (0..width).map(|u| (u as f32 - cx) / fx).collect();
        let mut row = Row {
            x: vec![0.0; width],
            y: vec![0.0; width],
            z: vec![0.0; width],
            valid: vec![false; width],
        };
        let mut skipped = 0;
        for v in 0..height {
            let y = (v as f32 - cy) / fy;
            let depth = &self.depth[v * width..(v + 1) * width];
            for (u, (&z, &x)) in depth.iter().zip(&xs).enumerate() {
                let c = [x * z, y * z, z];
                let p: [f32; 3] = std::array::from_fn(|r| {
                    m[(r, 0)] * c[0] + m[(r, 1)] * c[1] + m[(r, 2)] * c[2] + m[(r, 3)]
                });
                row.x[u] = p[0];
                row.y[u] = p[1];
                row.z[u] = p[2];
                row.valid[u] = z.is_finite() && z > 0.0 && z <= max_range;
            }
            skipped += row.valid.iter().filter(|&&ok| !ok).count();
            visit(v, &row);
        }
        Ok(skipped)
    }

    fn check(&self, d_f: usize) -> Result<(), ViewError> {
        let Intrinsics {
            fx,
            fy,
            width,
            height,
            ..
        } = self.intrinsics;
        let err = |reason: String| ViewError {
            view: self.name.to_string(),
            reason,
        };
        if self.depth.len() != width * height {
            return Err(err(format!(
                "depth has {} values, expected {width} x {height}",
                self.depth.len()
            )));
        }
        let s = self.features.stride;
        if s == 0 {
            return Err(err("feature stride must be at least 1".into()));
        }
        let (fw, fh) = (width.div_ceil(s), height.div_ceil(s));
        if self.features.data.len() != fw * fh * d_f {
            return Err(err(format!(
                "features have {} values, expected {fw} x {fh} x {d_f} (stride {s})",
                self.features.data.len()
            )));
        }
        if !(fx > 0.0 && fy > 0.0) {
            return Err(err(format!(
                "focal lengths must be positive, found fx = {fx}, fy = {fy}"
            )));
        }
        Ok(())
    }
}

/// Back-projects every valid pixel of `view` into `out`, in the world frame given the robot's
/// pose, with its feature; invalid pixels are counted in `out.skipped`.
pub fn back_project(
    view: &DepthView,
    robot_to_world: &Isometry3<f32>,
    max_range: f32,
    d_f: usize,
    out: &mut Cloud,
) -> Result<(), ViewError> {
    let origin = view.origin(robot_to_world);
    out.skipped += view.for_each_point(robot_to_world, max_range, d_f, |u, v, p| {
        out.points.push(p);
        out.features.extend_from_slice(view.feature(u, v, d_f));
        out.origins.push(origin);
    })?;
    Ok(())
}
