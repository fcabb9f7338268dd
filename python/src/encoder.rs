//! `glam.Encoder`: a vision-language encoder (SigLIP, SigLIP 2, CLIP) from a Hugging Face model
//! directory, on the CPU or a GPU: images to their embeddings and dense patch features, texts to
//! their embeddings, in one image-text space.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam_engine::backend::Cpu;
use glam_engine::model::{EncoderFamily, SharedEncoder};
use numpy::{PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{array, check_shape, value_error};

/// The checkpoint in `dir` (of `family` where one is asked for) on `backend` ('cpu', 'gpu' or
/// 'auto': a GPU where one opens).
pub fn load(dir: &Path, family: Option<EncoderFamily>, backend: &str) -> PyResult<SharedEncoder> {
    let gpu = crate::predictor::open_gpu(backend)?;
    SharedEncoder::load(family, dir, gpu.map(Arc::new), Cpu::default()).map_err(value_error)
}

#[pyclass(module = "glam._glam", frozen)]
pub struct Encoder {
    inner: SharedEncoder,
}

#[pymethods]
impl Encoder {
    #[new]
    #[pyo3(signature = (model_dir, backend = "auto"))]
    fn new(model_dir: PathBuf, backend: &str) -> PyResult<Self> {
        Ok(Self {
            inner: load(&model_dir, None, backend)?,
        })
    }

    /// Dimensions of the image-text space.
    #[getter]
    fn d_f(&self) -> usize {
        self.inner.config().embed_dim
    }

    /// The side of the square input the views are resized to.
    #[getter]
    fn image_size(&self) -> usize {
        self.inner.config().vision.image_size
    }

    /// `images`: uint8 [N, H, W, 3] RGB. Returns {'embeds': [N, D], 'patches': [N, G, G, D]},
    /// the image embeddings and the per-patch features (docs/encoder.md).
    fn encode_images<'py>(
        &self,
        py: Python<'py>,
        images: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let a = images
            .extract::<PyReadonlyArrayDyn<u8>>()
            .map_err(|_| PyTypeError::new_err("images: expected a numpy uint8 array [N, H, W, 3]"))?;
        check_shape("images", a.shape(), &[None, None, None, Some(3)])?;
        let (n, h, w) = (a.shape()[0], a.shape()[1], a.shape()[2]);
        if n == 0 || h == 0 || w == 0 {
            return Err(PyValueError::new_err(format!(
                "images: shape {:?}, expected at least one image of at least one pixel",
                a.shape()
            )));
        }
        let bytes: Vec<u8> = a.as_array().iter().copied().collect();
        let views: Vec<&[u8]> = bytes.chunks_exact(h * w * 3).collect();
        let out = py
            .detach(|| self.inner.encode_rgb(&views, h, w))
            .map_err(value_error)?;
        let (g, d) = (self.inner.config().vision.grid(), self.d_f());
        let dict = PyDict::new(py);
        dict.set_item("embeds", array(py, &[n, d], out.embeds)?)?;
        dict.set_item("patches", array(py, &[n, g, g, d], out.patches)?)?;
        Ok(dict)
    }

    /// `texts` through the checkpoint's tokenizer.json: [len(texts), D].
    fn encode_text<'py>(
        &self,
        py: Python<'py>,
        texts: Vec<String>,
    ) -> PyResult<Bound<'py, numpy::PyArrayDyn<f32>>> {
        let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
        let out = py
            .detach(|| self.inner.encode_text(&refs))
            .map_err(value_error)?;
        array(py, &[texts.len(), self.d_f()], out)
    }
}
