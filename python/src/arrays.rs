//! numpy arrays in and out: named tensors checked for dtype and shape, errors as `ValueError`
//! that name the array.

use std::collections::BTreeMap;
use std::path::Path;

use glam_engine::tensor::{FileTensor, OutTensor};
use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyKeyError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use safetensors::Dtype;

/// Any engine error as a Python `ValueError` carrying the engine's message.
pub fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The values of a numpy array as little-endian bytes, with its safetensors dtype and shape.
/// Accepted: float32, int32, int64, uint8, bool.
pub fn tensor(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<FileTensor> {
    fn take<T: numpy::Element + Copy, const N: usize>(
        obj: &Bound<'_, PyAny>,
        bytes: fn(T) -> [u8; N],
    ) -> Option<(Vec<usize>, Vec<u8>)> {
        let a = obj.extract::<PyReadonlyArrayDyn<T>>().ok()?;
        let shape = a.shape().to_vec();
        Some((shape, a.as_array().iter().flat_map(|&v| bytes(v)).collect()))
    }
    let found = if let Some(t) = take::<f32, 4>(obj, f32::to_le_bytes) {
        (Dtype::F32, t)
    } else if let Some(t) = take::<i32, 4>(obj, i32::to_le_bytes) {
        (Dtype::I32, t)
    } else if let Some(t) = take::<i64, 8>(obj, i64::to_le_bytes) {
        (Dtype::I64, t)
    } else if let Some(t) = take::<u8, 1>(obj, |v| [v]) {
        (Dtype::U8, t)
    } else if let Some(t) = take::<bool, 1>(obj, |v| [u8::from(v)]) {
        (Dtype::BOOL, t)
    } else {
        let kind = obj
            .getattr("dtype")
            .map(|d| d.to_string())
            .unwrap_or_else(|_| obj.get_type().to_string());
        return Err(PyTypeError::new_err(format!(
            "{name}: expected a numpy array of float32, int32, int64, uint8 or bool, found {kind}"
        )));
    };
    let (dtype, (shape, bytes)) = found;
    FileTensor::new(
        Path::new("<numpy>").into(),
        name.into(),
        dtype,
        shape,
        bytes,
    )
    .map_err(value_error)
}

/// Every entry of a dict of arrays as named tensors.
pub fn tensors(dict: &Bound<'_, PyDict>) -> PyResult<BTreeMap<String, FileTensor>> {
    dict.iter()
        .map(|(k, v)| {
            let name: String = k.extract()?;
            let t = tensor(&name, &v)?;
            Ok((name, t))
        })
        .collect()
}

/// A float32 array of `shape`, checked, as a flat vector.
pub fn f32s(
    name: &str,
    obj: &Bound<'_, PyAny>,
    shape: &[Option<usize>],
) -> PyResult<(Vec<usize>, Vec<f32>)> {
    let a = obj
        .extract::<PyReadonlyArrayDyn<f32>>()
        .map_err(|_| PyTypeError::new_err(format!("{name}: expected a numpy float32 array")))?;
    check_shape(name, a.shape(), shape)?;
    Ok((a.shape().to_vec(), a.as_array().iter().copied().collect()))
}

/// A float32 array of `shape`, checked, split along its first axis (the views) into one owned
/// vector each, as the engine's frames and feature maps hold them. That is the one copy of the
/// values: a C-contiguous array is read in place and copied view by view (a memcpy each), any
/// other layout element by element.
pub fn f32_views(
    name: &str,
    obj: &Bound<'_, PyAny>,
    shape: &[Option<usize>],
) -> PyResult<(Vec<usize>, Vec<Vec<f32>>)> {
    let a = obj
        .extract::<PyReadonlyArrayDyn<f32>>()
        .map_err(|_| PyTypeError::new_err(format!("{name}: expected a numpy float32 array")))?;
    check_shape(name, a.shape(), shape)?;
    let dims = a.shape().to_vec();
    let (n, size) = (dims[0], dims[1..].iter().product::<usize>());
    // Not `as_slice()` alone: it takes a Fortran-ordered array too, whose memory is not in the
    // row-major order the engine reads.
    let slice = a.is_c_contiguous().then(|| a.as_slice().ok()).flatten();
    let views = match slice {
        Some(s) => (0..n)
            .map(|i| s[i * size..(i + 1) * size].to_vec())
            .collect(),
        None => a
            .as_array()
            .outer_iter()
            .map(|v| v.iter().copied().collect())
            .collect(),
    };
    Ok((dims, views))
}

/// Checks `got` against `want`, where `None` takes any size.
pub fn check_shape(name: &str, got: &[usize], want: &[Option<usize>]) -> PyResult<()> {
    let fits =
        got.len() == want.len() && got.iter().zip(want).all(|(g, w)| w.is_none_or(|w| *g == w));
    if fits {
        return Ok(());
    }
    let want: Vec<String> = want
        .iter()
        .map(|w| w.map_or("*".into(), |v| v.to_string()))
        .collect();
    Err(PyValueError::new_err(format!(
        "{name}: expected shape [{}], found {got:?}",
        want.join(", ")
    )))
}

/// `dict[key]`, or a `KeyError` naming the key and what it holds.
pub fn need<'py>(dict: &Bound<'py, PyDict>, key: &str, what: &str) -> PyResult<Bound<'py, PyAny>> {
    dict.get_item(key)?
        .ok_or_else(|| PyKeyError::new_err(format!("observation has no '{key}' ({what})")))
}

/// A flat f32 vector as a numpy array of `shape` (moved, not copied).
pub fn array<'py>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<f32>,
) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
    data.into_pyarray(py).reshape(shape.to_vec())
}

/// Output tensors as a dict of numpy arrays.
pub fn out_dict<'py>(
    py: Python<'py>,
    tensors: &[(String, OutTensor)],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, t) in tensors {
        match t {
            OutTensor::F32(t) => d.set_item(name, array(py, &t.shape, t.data.clone())?)?,
            OutTensor::U8(shape, v) => {
                d.set_item(name, v.to_vec().into_pyarray(py).reshape(shape.clone())?)?
            }
            OutTensor::I32(shape, v) => {
                d.set_item(name, v.to_vec().into_pyarray(py).reshape(shape.clone())?)?
            }
            OutTensor::I64(shape, v) => {
                d.set_item(name, v.to_vec().into_pyarray(py).reshape(shape.clone())?)?
            }
        }
    }
    Ok(d)
}
