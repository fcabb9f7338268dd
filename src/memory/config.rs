//! How a memory is built: the one place its defaults live, for the CLI, the recorder, the agents
//! and the Python bindings.

/// The memory's own sizes. The map tokens GLaM reads are cut from its voxels at the model's
/// token size (`GlamConfig::token_size`), and the planner's grid at its cell
/// (`AgentConfig::cell`): three settings, equal by default, not one.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MemoryConfig {
    /// Metres per voxel of the fused map.
    pub voxel_size: f32,
    /// Detections of one category within this distance (m) are one landmark.
    pub merge_distance: f32,
    /// A landmark is dropped after this many misses (its confidence halved at each).
    pub miss_limit: u32,
    /// Metres between the place graph's places.
    pub place_spacing: f32,
}

impl Default for MemoryConfig {
    fn default() -> Self {
        Self {
            voxel_size: 0.1,
            merge_distance: 0.5,
            miss_limit: 3,
            place_spacing: 1.0,
        }
    }
}
