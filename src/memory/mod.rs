//! The spatiotemporal memory (DESIGN.md section 5, steps 2-4): depth back-projection, voxel
//! fusion into a sparse voxel map with occupancy, landmarks, the place graph, spatial questions,
//! map tokens for GLaM, and save/load.

mod camera;
mod error;
mod landmarks;
mod places;
pub mod questions;
mod render;
mod store;
mod tokens;
mod voxels;

pub use camera::{back_project, Cloud, DepthView, Intrinsics};
pub use error::MemoryError;
pub use landmarks::{Detection, Landmark, LandmarkMemory, LandmarkUpdate};
pub use places::{line_of_sight, Place, PlaceGraph};
pub use tokens::{map_tokens, MapInputs, StepTokens, TokenHistory};
pub use voxels::{fuse_segments, segment_points, Occupancy, Segments, Voxel, VoxelMap};

/// The whole memory: voxels, landmarks and the place graph, saved and loaded together.
#[derive(Clone, Debug, PartialEq)]
pub struct Memory {
    pub voxels: VoxelMap,
    pub landmarks: LandmarkMemory,
    pub places: PlaceGraph,
}
