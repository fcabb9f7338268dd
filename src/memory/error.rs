use std::path::PathBuf;

/// Errors of the memory: bad observations and unreadable memory files.
#[derive(Debug, thiserror::Error)]
pub enum MemoryError {
    #[error("view '{view}': {reason}")]
    View { view: String, reason: String },
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
}
