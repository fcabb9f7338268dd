//! Reading and writing plain safetensors files of inputs and outputs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use safetensors::{tensor::TensorView, Dtype, SafeTensors};

use super::{IntTensor, Tensor, TensorError};

/// One tensor read from a file, kept with its dtype until the reader asks for a type.
pub struct FileTensor {
    pub path: PathBuf,
    pub name: String,
    pub dtype: Dtype,
    pub shape: Vec<usize>,
    bytes: Vec<u8>,
}

impl FileTensor {
    /// A tensor from little-endian `bytes` of `dtype` (from a file or from memory, such as a
    /// numpy array; `path` names the source in errors). The byte count must match the shape.
    pub fn new(
        path: PathBuf,
        name: String,
        dtype: Dtype,
        shape: Vec<usize>,
        bytes: Vec<u8>,
    ) -> Result<Self, TensorError> {
        let want = shape.iter().product::<usize>() * dtype.bitsize() / 8;
        if bytes.len() != want {
            return Err(TensorError::Corrupt {
                path,
                reason: format!(
                    "tensor {name}: {} bytes for shape {shape:?} of {dtype:?}, expected {want}",
                    bytes.len()
                ),
            });
        }
        Ok(Self {
            path,
            name,
            dtype,
            shape,
            bytes,
        })
    }

    /// The raw little-endian values.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    fn dtype_error(&self, expected: &str) -> TensorError {
        TensorError::Dtype {
            path: self.path.clone(),
            name: self.name.clone(),
            expected: expected.into(),
            found: format!("{:?}", self.dtype),
        }
    }

    /// The values as f32; the file must hold F32.
    pub fn to_f32(&self) -> Result<Tensor, TensorError> {
        if self.dtype != Dtype::F32 {
            return Err(self.dtype_error("F32"));
        }
        let data = self
            .bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        Ok(Tensor::new(&self.shape, data))
    }

    /// The values widened to i64; the file must hold an integer or boolean type.
    pub fn to_i64(&self) -> Result<IntTensor, TensorError> {
        let b = &self.bytes;
        let data: Vec<i64> = match self.dtype {
            Dtype::I64 => b
                .chunks_exact(8)
                .map(|c| i64::from_le_bytes(c.try_into().unwrap_or_default()))
                .collect(),
            Dtype::I32 => b
                .chunks_exact(4)
                .map(|c| i64::from(i32::from_le_bytes([c[0], c[1], c[2], c[3]])))
                .collect(),
            Dtype::I16 => b
                .chunks_exact(2)
                .map(|c| i64::from(i16::from_le_bytes([c[0], c[1]])))
                .collect(),
            Dtype::U8 | Dtype::BOOL => b.iter().map(|&v| i64::from(v)).collect(),
            Dtype::I8 => b.iter().map(|&v| i64::from(v as i8)).collect(),
            _ => return Err(self.dtype_error("an integer type (I64, I32, I16, I8, U8, BOOL)")),
        };
        Ok(IntTensor::new(&self.shape, data))
    }
}

/// Reads every tensor of a safetensors file, by name.
pub fn read_tensors(path: &Path) -> Result<BTreeMap<String, FileTensor>, TensorError> {
    let bytes = std::fs::read(path).map_err(|source| TensorError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let st = SafeTensors::deserialize(&bytes).map_err(|e| TensorError::Corrupt {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    Ok(st
        .tensors()
        .into_iter()
        .map(|(name, view)| {
            let t = FileTensor {
                path: path.to_path_buf(),
                name: name.clone(),
                dtype: view.dtype(),
                shape: view.shape().to_vec(),
                bytes: view.data().to_vec(),
            };
            (name, t)
        })
        .collect())
}

/// A tensor to write: f32 values, u8 flags, or integers.
pub enum OutTensor<'a> {
    F32(&'a Tensor),
    U8(Vec<usize>, &'a [u8]),
    I32(Vec<usize>, &'a [i32]),
    I64(Vec<usize>, &'a [i64]),
}

/// Writes tensors to a safetensors file.
pub fn write_tensors(path: &Path, tensors: &[(String, OutTensor)]) -> Result<(), TensorError> {
    let views = tensors
        .iter()
        .map(|(name, t)| {
            let view = match t {
                OutTensor::F32(t) => {
                    TensorView::new(Dtype::F32, t.shape.clone(), bytemuck::cast_slice(&t.data))
                }
                OutTensor::U8(shape, data) => TensorView::new(Dtype::U8, shape.clone(), data),
                OutTensor::I32(shape, data) => {
                    TensorView::new(Dtype::I32, shape.clone(), bytemuck::cast_slice(data))
                }
                OutTensor::I64(shape, data) => {
                    TensorView::new(Dtype::I64, shape.clone(), bytemuck::cast_slice(data))
                }
            }
            .map_err(|e| TensorError::Value {
                path: path.to_path_buf(),
                name: name.clone(),
                reason: e.to_string(),
            })?;
            Ok((name.clone(), view))
        })
        .collect::<Result<Vec<_>, TensorError>>()?;
    safetensors::serialize_to_file(views, None, path).map_err(|e| TensorError::Write {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}
