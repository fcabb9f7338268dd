//! `glam.Predictor`: a model directory loaded once, predictions and scores on dicts of numpy
//! arrays with the tensor names and shapes of `glam predict`, and the cached context.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam_engine::backend::cpu::Precision;
use glam_engine::backend::gpu::Gpu;
use glam_engine::model::{Glam, GlamBatch, GlamContext, GlamOutput, Prediction};
use glam_engine::tensor::FileTensor;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use safetensors::Dtype;

use crate::arrays::{array, check_shape, out_dict, tensors, value_error};

/// The model on the chosen backend: "cpu", "gpu" (any adapter, software ones too) or "auto"
/// (a hardware GPU if there is one, else the CPU, also when the GPU fails later), at the CPU
/// precision "f32" or "bf16" (a CPU path: "auto" then picks the CPU). Returns the model and the
/// backend's name.
/// The GPU of `backend`: none for 'cpu', the adapter (or an error) for 'gpu', one where it
/// opens for 'auto'.
pub fn open_gpu(backend: &str) -> PyResult<Option<Gpu>> {
    match backend {
        "cpu" => Ok(None),
        "gpu" => Gpu::new(true)
            .map(Some)
            .map_err(|e| value_error(format!("backend 'gpu': {e}"))),
        "auto" => Ok(Gpu::new(false).ok()),
        other => Err(PyValueError::new_err(format!(
            "backend {other:?}: expected 'cpu', 'gpu' or 'auto'"
        ))),
    }
}

pub fn load(model_dir: &Path, backend: &str, precision: &str) -> PyResult<(Glam, String)> {
    let precision = match precision {
        "f32" => Precision::F32,
        "bf16" => Precision::Bf16,
        other => {
            return Err(PyValueError::new_err(format!(
                "precision {other:?}: expected 'f32' or 'bf16'"
            )))
        }
    };
    let mut glam = Glam::load(model_dir).map_err(value_error)?;
    glam.set_precision(precision);
    let gpu = match (backend, precision) {
        ("auto", Precision::Bf16) => None,
        ("gpu", Precision::Bf16) => {
            return Err(PyValueError::new_err(
                "precision 'bf16' is a CPU path: use backend 'cpu' (the GPU computes in f32)",
            ))
        }
        _ => open_gpu(backend)?,
    };
    let name = match gpu {
        Some(g) => {
            let name = format!("gpu ({})", g.adapter.name);
            glam.use_gpu(Arc::new(g));
            if backend == "auto" {
                glam.fall_back_to_cpu();
            }
            name
        }
        None => "cpu".to_string(),
    };
    Ok((glam, name))
}

#[pyclass(module = "glam._glam", frozen)]
pub struct Predictor {
    glam: Arc<Glam>,
    backend: String,
}

impl Predictor {
    fn batch(&self, inputs: &Bound<'_, PyDict>, goal: Option<&str>) -> PyResult<GlamBatch> {
        let ids = goal
            .map(|g| self.glam.tokenize(g))
            .transpose()
            .map_err(value_error)?;
        GlamBatch::from_tensors(
            Path::new("<inputs>"),
            tensors(inputs)?,
            &self.glam.config,
            ids.as_deref(),
        )
        .map_err(value_error)
    }

    fn run<'py>(&self, py: Python<'py>, batch: GlamBatch) -> PyResult<Bound<'py, PyDict>> {
        let glam = self.glam.clone();
        let out: GlamOutput = py
            .detach(move || glam.run_batch(&batch))
            .map_err(value_error)?;
        let columns = out.score_columns();
        out_dict(py, &out.tensors(&columns))
    }
}

#[pymethods]
impl Predictor {
    #[new]
    #[pyo3(signature = (model_dir, backend = "auto", precision = "f32"))]
    fn new(model_dir: PathBuf, backend: &str, precision: &str) -> PyResult<Self> {
        let (glam, backend) = load(&model_dir, backend, precision)?;
        Ok(Self {
            glam: Arc::new(glam),
            backend,
        })
    }

    /// "cpu" or "gpu (adapter name)".
    #[getter]
    fn backend(&self) -> String {
        self.backend.clone()
    }

    /// "f32" or "bf16": how the CPU path's linear layers multiply.
    #[getter]
    fn precision(&self) -> &'static str {
        self.glam.precision().name()
    }

    /// The model's glam.json sizes: d_f, n, h, f, q, d_w, token_size, max_abs_coord,
    /// token_order_version and levels (None in version 1).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = &self.glam.config;
        let d = PyDict::new(py);
        d.set_item("d_f", c.d_f)?;
        d.set_item("n", c.n)?;
        d.set_item("h", c.h)?;
        d.set_item("f", c.f)?;
        d.set_item("q", c.q)?;
        d.set_item("d_w", c.d_w)?;
        d.set_item("token_size", c.token_size)?;
        d.set_item("max_abs_coord", c.max_abs_coord)?;
        d.set_item("token_order_version", c.token_order_version)?;
        d.set_item("levels", c.levels)?;
        Ok(d)
    }

    /// The goal text's token ids.
    fn tokenize(&self, text: &str) -> PyResult<Vec<i64>> {
        self.glam.tokenize(text).map_err(value_error)
    }

    /// Predictions for a batch: `inputs` maps the names of `glam predict` to arrays with a
    /// leading batch dimension B. Returns `future_map [B, F, Q, D_f]`, `waypoint_latents
    /// [B, F, D_w]`, `waypoints [B, F, 3]` and, when the inputs have targets, the scores.
    /// `goal` (text) replaces `goal_ids` and `goal_mask` for every sample.
    #[pyo3(signature = (inputs, goal = None))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        inputs: &Bound<'py, PyDict>,
        goal: Option<&str>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let batch = self.batch(inputs, goal)?;
        self.run(py, batch)
    }

    /// As `predict`, for inputs that must have targets: the outputs with `loss_map`,
    /// `loss_waypoint`, `loss`, `translation_error_m`, `heading_error_deg` (NaN where undefined)
    /// and the flags `has_map_target`, `has_waypoint_target`.
    fn score<'py>(
        &self,
        py: Python<'py>,
        inputs: &Bound<'py, PyDict>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let batch = self.batch(inputs, None)?;
        if batch.targets.is_none() {
            return Err(PyValueError::new_err(
                "score: the inputs have no targets (target_map, target_mask, target_waypoints, \
                 waypoint_mask)",
            ));
        }
        self.run(py, batch)
    }

    /// The context of one sample (the names of `glam predict` without the batch dimension, and
    /// no query_coords), run once; read it with any number of query sets.
    fn context(&self, py: Python<'_>, sample: &Bound<'_, PyDict>) -> PyResult<Context> {
        // One sample becomes a batch of one, with placeholder queries, so that it is checked
        // exactly as a `glam predict` file is.
        let mut named = tensors(sample)?;
        if named.contains_key("query_coords") {
            return Err(PyValueError::new_err(
                "context: query_coords belong to Context.read, not to the context",
            ));
        }
        for t in named.values_mut() {
            let mut shape = vec![1];
            shape.extend(&t.shape);
            *t = FileTensor::new(
                t.path.clone(),
                t.name.clone(),
                t.dtype,
                shape,
                t.bytes().to_vec(),
            )
            .map_err(value_error)?;
        }
        let f = self.glam.config.f;
        let q = FileTensor::new(
            Path::new("<inputs>").into(),
            "query_coords".into(),
            Dtype::I32,
            vec![1, f, 1, 3],
            vec![0; f * 12],
        )
        .map_err(value_error)?;
        named.insert("query_coords".into(), q);
        let batch = GlamBatch::from_tensors(Path::new("<sample>"), named, &self.glam.config, None)
            .map_err(value_error)?;
        let glam = self.glam.clone();
        let sample = batch.samples.into_iter().next().expect("a batch of one");
        let ctx = py
            .detach(move || glam.context(&sample))
            .map_err(value_error)?;
        Ok(Context {
            glam: self.glam.clone(),
            ctx,
        })
    }
}

/// A sample's context, computed once; each read answers a new set of queries from it.
#[pyclass(module = "glam._glam", unsendable)]
pub struct Context {
    glam: Arc<Glam>,
    ctx: GlamContext,
}

#[pymethods]
impl Context {
    /// Tokens in the context (goal, pose, valid map tokens).
    fn __len__(&self) -> usize {
        self.ctx.len()
    }

    /// `query_coords [F, Q, 3]` (int32 or int64): `future_map [F, Q, D_f]`, `waypoint_latents
    /// [F, D_w]`, `waypoints [F, 3]`.
    fn read<'py>(
        &self,
        py: Python<'py>,
        query_coords: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let t = crate::arrays::tensor("query_coords", query_coords)?;
        let c = &self.glam.config;
        check_shape("query_coords", &t.shape, &[Some(c.f), None, Some(3)])?;
        let coords: Vec<[i32; 3]> = t
            .to_i64()
            .map_err(value_error)?
            .data
            .chunks_exact(3)
            .map(|v| {
                let conv = |x: i64| {
                    i32::try_from(x).map_err(|_| {
                        PyValueError::new_err(format!(
                            "query_coords: value {x} does not fit in i32"
                        ))
                    })
                };
                Ok([conv(v[0])?, conv(v[1])?, conv(v[2])?])
            })
            .collect::<PyResult<_>>()?;
        let p: Prediction = self.glam.read(&self.ctx, &coords).map_err(value_error)?;
        let d = PyDict::new(py);
        d.set_item(
            "future_map",
            array(py, &[c.f, p.queries, c.d_f], p.future_map)?,
        )?;
        d.set_item(
            "waypoint_latents",
            array(py, &[c.f, c.d_w], p.waypoint_latents)?,
        )?;
        d.set_item("waypoints", array(py, &[c.f, 3], p.waypoints)?)?;
        Ok(d)
    }
}
