//! The observation dict: what `Sim` returns and what `NavAgent.act` and `Memory.observe` take.
//! Keys, shapes and frames are documented in python/glam/__init__.py.

use glam_engine::robot::{
    Action, CameraFrame, FeatureMap, Intrinsics, Observation, Pose, ViewDetection,
};
use nalgebra::{Isometry3, Matrix3, Matrix4, Translation3, UnitQuaternion};
use numpy::{IntoPyArray, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays::{array, f32_views, f32s, need};

/// View names in the order of the four cameras of the rig.
const VIEWS: [&str; 4] = ["front", "left", "back", "right"];

/// An observation taken apart: the engine's observation, the frames' features, the goal.
pub struct Parsed {
    pub obs: Observation,
    pub features: Vec<FeatureMap>,
    pub goal: Option<String>,
    pub goal_feature: Option<Vec<f32>>,
}

pub fn action_name(a: Action) -> &'static str {
    match a {
        Action::Forward => "move_forward",
        Action::TurnLeft => "turn_left",
        Action::TurnRight => "turn_right",
        Action::Stop => "stop",
    }
}

pub fn parse_action(name: &str) -> PyResult<Action> {
    Ok(match name {
        "move_forward" => Action::Forward,
        "turn_left" => Action::TurnLeft,
        "turn_right" => Action::TurnRight,
        "stop" => Action::Stop,
        other => {
            return Err(PyValueError::new_err(format!(
                "action {other:?}: expected 'move_forward', 'turn_left', 'turn_right' or 'stop'"
            )))
        }
    })
}

fn isometry(name: &str, m: &[f32]) -> PyResult<Isometry3<f32>> {
    let m = Matrix4::from_row_slice(m);
    let r: Matrix3<f32> = m.fixed_view::<3, 3>(0, 0).into();
    let off = (r.transpose() * r - Matrix3::identity()).abs().max();
    if off > 1e-3 || (r.determinant() - 1.0).abs() > 1e-3 || m[(3, 3)] != 1.0 {
        return Err(PyValueError::new_err(format!(
            "{name}: not a rigid transform (rotation part off orthonormal by {off:.1e}, det {:.4})",
            r.determinant()
        )));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        UnitQuaternion::from_matrix(&r),
    ))
}

fn optional<'py>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
    Ok(d.get_item(key)?.filter(|v| !v.is_none()))
}

/// Reads an observation dict whose features have `d_f` dims (None: it has none, the reader
/// encodes its `rgb`).
pub fn parse(d: &Bound<'_, PyDict>, d_f: Option<usize>) -> PyResult<Parsed> {
    let (_, pose) = f32s(
        "pose",
        &need(d, "pose", "x, y (m), yaw (rad) in the map frame")?,
        &[Some(3)],
    )?;
    let pose = Pose {
        x: pose[0],
        y: pose[1],
        yaw: pose[2],
    };
    if !pose.x.is_finite() || !pose.y.is_finite() || !pose.yaw.is_finite() {
        return Err(PyValueError::new_err(format!("pose: not finite: {pose:?}")));
    }
    let (ds, mut depth) = f32_views(
        "depth",
        &need(d, "depth", "[V, H, W] metres")?,
        &[None, None, None],
    )?;
    let (v, h, w) = (ds[0], ds[1], ds[2]);
    let (_, k) = f32s(
        "intrinsics",
        &need(d, "intrinsics", "[V, 4]: fx, fy, cx, cy")?,
        &[Some(v), Some(4)],
    )?;
    let (_, poses) = f32s(
        "camera_to_robot",
        &need(
            d,
            "camera_to_robot",
            "[V, 4, 4] camera poses in the robot frame",
        )?,
        &[Some(v), Some(4), Some(4)],
    )?;
    // The features of each frame, where they come with the observation (`d_f`: None where the
    // agent computes them itself from `rgb`).
    let (stride, feats) = match d_f {
        Some(d_f) => {
            let stride: usize = match optional(d, "feature_stride")? {
                Some(s) => s.extract()?,
                None => 1,
            };
            if stride == 0 {
                return Err(PyValueError::new_err("feature_stride: must be >= 1"));
            }
            let (fh, fw) = (h.div_ceil(stride), w.div_ceil(stride));
            // One copy of the features, straight into the maps the engine takes (it takes
            // owned vectors: `ProvidedFeatures::give_frames`).
            let (_, feats) = f32_views(
                "features",
                &need(
                    d,
                    "features",
                    "[V, ceil(H/stride), ceil(W/stride), D_f] float32",
                )?,
                &[Some(v), Some(fh), Some(fw), Some(d_f)],
            )?;
            (stride, feats)
        }
        None => {
            need(d, "rgb", "uint8 [V, H, W, 3]: the agent's encoder reads the colour images")?;
            (1, vec![])
        }
    };
    let rgb: Option<Vec<u8>> = match optional(d, "rgb")? {
        Some(a) => {
            let a = a
                .extract::<PyReadonlyArrayDyn<u8>>()
                .map_err(|_| PyTypeError::new_err("rgb: expected a numpy uint8 array"))?;
            crate::arrays::check_shape("rgb", a.shape(), &[Some(v), Some(h), Some(w), Some(3)])?;
            Some(a.as_array().iter().copied().collect())
        }
        None => None,
    };
    let px = h * w;
    let mut frames = vec![];
    for i in 0..v {
        let name = VIEWS
            .get(i)
            .map_or_else(|| format!("view{i}"), |n| n.to_string());
        frames.push(CameraFrame {
            camera_to_robot: isometry(
                &format!("camera_to_robot[{i}]"),
                &poses[i * 16..(i + 1) * 16],
            )?,
            name,
            intrinsics: Intrinsics {
                fx: k[i * 4],
                fy: k[i * 4 + 1],
                cx: k[i * 4 + 2],
                cy: k[i * 4 + 3],
                width: w,
                height: h,
            },
            depth: std::mem::take(&mut depth[i]),
            rgb: rgb
                .as_ref()
                .map_or_else(Vec::new, |r| r[i * px * 3..(i + 1) * px * 3].to_vec()),
            instances: None,
        });
    }
    let features = feats
        .into_iter()
        .map(|data| FeatureMap {
            stride,
            d_f: d_f.unwrap_or_default(),
            data,
        })
        .collect();
    let mut detections = vec![];
    if let Some(list) = optional(d, "detections")? {
        let list = list
            .cast::<PyList>()
            .map_err(|_| PyTypeError::new_err("detections: expected a list of dicts"))?;
        for (j, item) in list.iter().enumerate() {
            let name = format!("detections[{j}]");
            let det = item
                .cast::<PyDict>()
                .map_err(|_| PyTypeError::new_err(format!("{name}: expected a dict")))?;
            let field = |key: &str| {
                det.get_item(key)?
                    .ok_or_else(|| PyValueError::new_err(format!("{name}: no '{key}'")))
            };
            let view: usize = field("view")?.extract()?;
            if view >= v {
                return Err(PyValueError::new_err(format!(
                    "{name}: view {view}, but there are {v} views"
                )));
            }
            let pixels: Vec<u32> = if let Some(m) = det.get_item("mask")? {
                let m = m.extract::<PyReadonlyArrayDyn<bool>>().map_err(|_| {
                    PyTypeError::new_err(format!("{name}: mask: expected a bool array"))
                })?;
                crate::arrays::check_shape(
                    &format!("{name}: mask"),
                    m.shape(),
                    &[Some(h), Some(w)],
                )?;
                m.as_array()
                    .iter()
                    .enumerate()
                    .filter(|(_, &on)| on)
                    .map(|(i, _)| i as u32)
                    .collect()
            } else {
                let p: Vec<i64> = field("pixels")?.extract()?;
                p.iter()
                    .map(|&i| {
                        u32::try_from(i)
                            .ok()
                            .filter(|&i| (i as usize) < px)
                            .ok_or_else(|| {
                                PyValueError::new_err(format!(
                                    "{name}: pixel {i} outside the {w}x{h} view"
                                ))
                            })
                    })
                    .collect::<PyResult<_>>()?
            };
            detections.push(ViewDetection {
                view,
                category: field("category")?.extract()?,
                pixels,
                confidence: field("confidence")?.extract()?,
                instance: None,
            });
        }
    }
    let goal_feature = match optional(d, "goal_feature")? {
        Some(g) => Some(f32s("goal_feature", &g, &[d_f])?.1),
        None => None,
    };
    Ok(Parsed {
        obs: Observation {
            step: match optional(d, "step")? {
                Some(s) => s.extract().map_err(|_| {
                    PyValueError::new_err(format!("step: expected an integer >= 0, found {s:?}"))
                })?,
                None => 0,
            },
            robot_to_world: pose.robot_to_world(),
            pose,
            frames,
            detections,
            collided: match optional(d, "collided")? {
                Some(c) => c.extract()?,
                None => false,
            },
            done: false,
        },
        features,
        goal: optional(d, "goal")?.map(|g| g.extract()).transpose()?,
        goal_feature,
    })
}

/// The dict of an observation with its frames' features and the episode's goal.
pub fn to_dict<'py>(
    py: Python<'py>,
    obs: &Observation,
    features: &[FeatureMap],
    goal: &str,
    goal_feature: &[f32],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("step", obs.step)?;
    d.set_item(
        "pose",
        vec![obs.pose.x, obs.pose.y, obs.pose.yaw].into_pyarray(py),
    )?;
    d.set_item("collided", obs.collided)?;
    d.set_item("done", obs.done)?;
    d.set_item("goal", goal)?;
    d.set_item("goal_feature", goal_feature.to_vec().into_pyarray(py))?;
    let v = obs.frames.len();
    if let Some(f0) = obs.frames.first() {
        let (h, w) = (f0.intrinsics.height, f0.intrinsics.width);
        let cat = |f: &dyn Fn(&CameraFrame) -> Vec<f32>| {
            obs.frames.iter().flat_map(f).collect::<Vec<f32>>()
        };
        d.set_item("depth", array(py, &[v, h, w], cat(&|f| f.depth.clone()))?)?;
        let rgb: Vec<u8> = obs.frames.iter().flat_map(|f| f.rgb.clone()).collect();
        d.set_item("rgb", rgb.into_pyarray(py).reshape(vec![v, h, w, 3])?)?;
        let ids: Vec<u32> = obs
            .frames
            .iter()
            .flat_map(|f| f.instances.clone().unwrap_or_else(|| vec![0; h * w]))
            .collect();
        d.set_item("instances", ids.into_pyarray(py).reshape(vec![v, h, w])?)?;
        d.set_item(
            "intrinsics",
            array(
                py,
                &[v, 4],
                cat(&|f| {
                    let k = f.intrinsics;
                    vec![k.fx, k.fy, k.cx, k.cy]
                }),
            )?,
        )?;
        d.set_item(
            "camera_to_robot",
            array(
                py,
                &[v, 4, 4],
                cat(&|f| {
                    f.camera_to_robot
                        .to_homogeneous()
                        .transpose()
                        .as_slice()
                        .to_vec()
                }),
            )?,
        )?;
        let stride = features.first().map_or(1, |m| m.stride);
        let d_f = features.first().map_or(0, |m| m.d_f);
        d.set_item("feature_stride", stride)?;
        d.set_item(
            "features",
            array(
                py,
                &[v, h.div_ceil(stride), w.div_ceil(stride), d_f],
                features.iter().flat_map(|m| m.data.clone()).collect(),
            )?,
        )?;
    }
    let dets = PyList::empty(py);
    for det in &obs.detections {
        let x = PyDict::new(py);
        x.set_item("view", det.view)?;
        x.set_item("category", &det.category)?;
        x.set_item("confidence", det.confidence)?;
        x.set_item("pixels", det.pixels.clone().into_pyarray(py))?;
        dets.append(x)?;
    }
    d.set_item("detections", dets)?;
    Ok(d)
}
