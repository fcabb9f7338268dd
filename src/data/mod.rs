//! The data path: episodes recorded as MCAP (Foxglove schemas in protobuf where they exist),
//! recordings read back (their maps rebuilt from their frames), and sliced into multi-timescale
//! prediction samples in the layout `glam predict` reads.

pub mod foxglove;
mod framing;
mod pack;
mod parts;
mod read;
mod record;
mod score;
mod slice;
mod slicing;
pub mod topics;

use std::path::{Path, PathBuf};

pub use pack::{SliceOutcome, SliceStats};
pub use parts::{merge_parts, slice_part, PartOutcome};
pub use read::{RecordedStep, Recording};
pub use record::{record_episode, record_expert, Encoding, Recorded, Recorder};
pub use score::{part, score_shards, shard_files, ScoreRow, ScoreSummary};
pub use slice::{samples, scene_map, slice};
pub use slicing::{QuerySampling, Reveal, SliceConfig, SlicedSample};

#[derive(Debug, thiserror::Error)]
pub enum DataError {
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
    #[error("{path}: topic {topic}: {reason}")]
    Topic {
        path: PathBuf,
        topic: String,
        reason: String,
    },
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error(transparent)]
    Memory(#[from] crate::memory::MemoryError),
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    #[error(transparent)]
    Nav(#[from] crate::nav::NavError),
}

impl DataError {
    fn file(path: &Path, e: impl std::fmt::Display) -> Self {
        Self::File {
            path: path.to_path_buf(),
            reason: e.to_string(),
        }
    }
}
