use std::path::PathBuf;

use crate::tensor::TensorError;

/// Errors of building a model or running it on user input. Each names the file, field, tensor
/// or input concerned, and the expected and found values.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error(transparent)]
    Tensor(#[from] TensorError),
    #[error("{path}: unknown model_type '{found}' (expected {expected})")]
    UnknownModelType {
        path: PathBuf,
        found: String,
        expected: &'static str,
    },
    #[error("{path}: field '{field}': {reason}")]
    Config {
        path: PathBuf,
        field: String,
        reason: String,
    },
    #[error("{path}: tensor '{name}' is missing")]
    MissingTensor { path: PathBuf, name: String },
    #[error("{path}: tensor '{name}' has shape {found:?}, expected {expected:?}")]
    TensorShape {
        path: PathBuf,
        name: String,
        expected: Vec<usize>,
        found: Vec<usize>,
    },
    #[error("{path}: tensor '{name}': {reason}")]
    InputFile {
        path: PathBuf,
        name: String,
        reason: String,
    },
    #[error(transparent)]
    Gpu(#[from] crate::backend::gpu::GpuError),
    #[error("input '{name}': {reason}")]
    Input { name: String, reason: String },
}

impl ModelError {
    pub(crate) fn input(name: &str, reason: impl Into<String>) -> Self {
        ModelError::Input {
            name: name.to_string(),
            reason: reason.into(),
        }
    }
}
