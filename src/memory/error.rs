use std::path::PathBuf;

/// Errors of the memory: bad observations and unreadable memory files.
#[derive(Debug, thiserror::Error)]
pub enum MemoryError {
    #[error(transparent)]
    View(#[from] crate::perception::ViewError),
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
    /// An input other than a view (a goal feature, a detection) that is not as expected.
    #[error("{0}")]
    Input(String),
    #[error(transparent)]
    Feature(#[from] crate::robot::FeatureError),
    /// The device that fuses the views failed.
    #[error("voxel fusion on the GPU: {0}")]
    Gpu(#[from] crate::backend::gpu::GpuError),
}
