//! The map an agent's perception makes, as a recording derives it: how its perception is set up (written once, at step 0), and a
//! per-step check of the map tokens. A recording stores the frames, not the map: the map's
//! features change at every voxel a step sees (a running mean), about 8,000 tokens of D_f
//! floats a step in hard homes, over a megabyte; the frames that made them compress to a
//! tenth of that. Reading rebuilds each step's map from the frames with the same perception,
//! and the check says whether it is the one the recorder had, bit for bit.

use super::AgentConfig;
use crate::memory::{Memory, MemoryConfig};
use crate::model::{FeatureSource, SharedEncoder};
use crate::perception::Perception;
use crate::planner::{map_frontier, MapFrontier};
use crate::robot::{FeatureService, Observation, Pose};
use crate::sim::{Scene, Simulator, SyntheticFeatures, CELL};
use crate::tokens::{map_tokens, StepTokens};

/// Metres between the places [`MapConfig::full_map`] sees the scene from.
pub const FULL_MAP_SPACING: f32 = 1.0;

/// The perception that made a recording's map: the simulator's synthetic features of the
/// episode's scene, or an encoder's of the frames' colour images, fused into a fresh memory.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MapConfig {
    /// Where the features come from (recordings from before encoders: synthetic). An
    /// encoder's map is rebuilt by running it on the CPU, so the reader needs its directory.
    #[serde(default)]
    pub features: FeatureSource,
    pub d_f: usize,
    pub voxel_size: f32,
    /// The side of a map token's voxel.
    pub token_size: f32,
    pub max_range: f32,
    /// Every how many mask pixels one is back-projected for a detection.
    pub mask_stride: usize,
    /// The camera views in the order they are fused (the sums are not associative).
    pub views: Vec<String>,
}

impl MapConfig {
    /// A map of the memory's default voxels cut into tokens of `token_size` (the model's), as
    /// the engine's agents make it: detections sampled every 4 mask pixels, the views taken
    /// from the recording's first observation.
    pub fn new(d_f: usize, token_size: f32, max_range: f32) -> Self {
        Self {
            features: FeatureSource::Synthetic,
            d_f,
            voxel_size: MemoryConfig::default().voxel_size,
            token_size,
            max_range,
            mask_stride: 4,
            views: vec![],
        }
    }

    /// The recorder's perception of `scene`, the same for the reader.
    pub fn perception(&self, scene: &Scene) -> Result<Perception, String> {
        let service: Box<dyn FeatureService + Send> = match &self.features {
            FeatureSource::Synthetic => {
                let mut service = SyntheticFeatures::new(self.d_f, 1);
                service.set_scene(scene);
                Box::new(service)
            }
            FeatureSource::Encoder { family, dir } => {
                let e = SharedEncoder::cached_cpu(*family, dir)
                    .map_err(|e| format!("the map's features {}: {e}", self.features))?;
                if e.config().embed_dim != self.d_f {
                    return Err(format!(
                        "the map's features {} have D_f = {}, the map {}",
                        self.features,
                        e.config().embed_dim,
                        self.d_f
                    ));
                }
                e.service()
            }
        };
        Ok(Perception {
            service,
            max_range: self.max_range,
            mask_stride: self.mask_stride,
        })
    }

    pub fn memory(&self) -> Memory {
        let config = MemoryConfig {
            voxel_size: self.voxel_size,
            ..MemoryConfig::default()
        };
        Memory::new(&config, self.d_f)
    }

    pub fn tokens(&self, memory: &Memory) -> StepTokens {
        map_tokens(&memory.voxels, self.token_size)
    }

    /// The token voxels of everything in the scene `sim` was reset on, as this perception
    /// fuses it: the scene seen from every [`FULL_MAP_SPACING`] metres of its free floor with
    /// all four views. What a memory holds once everything is seen: the truth of
    /// `oracle-map` and of the slicer's `--reveal scene`. An error where `sim` holds no
    /// episode or the perception fails (an encoder's: it runs on the CPU over every place).
    pub fn full_map(&self, sim: &Simulator) -> Result<StepTokens, String> {
        let no_episode = || "the simulator holds no episode".to_string();
        let (scene, grid) = (
            sim.scene().ok_or_else(no_episode)?,
            sim.grid().ok_or_else(no_episode)?,
        );
        let mut perception = self.perception(scene)?;
        let mut memory = self.memory();
        let step = (FULL_MAP_SPACING / CELL).round().max(1.0) as usize;
        let mut seen = 0u32;
        for cy in (0..grid.h).step_by(step) {
            for cx in (0..grid.w).step_by(step) {
                let [x, y] = grid.centre(cy * grid.w + cx);
                if !grid.is_free(x, y) {
                    continue;
                }
                let pose = Pose { x, y, yaw: 0.0 };
                let obs = Observation {
                    step: seen,
                    pose,
                    robot_to_world: pose.robot_to_world(),
                    frames: sim.config.rig.render(scene, &pose),
                    detections: vec![],
                    collided: false,
                    done: false,
                };
                perception
                    .update(&mut memory, &obs, u64::from(seen), &mut Default::default())
                    .map_err(|e| format!("seeing the scene from ({x:.1}, {y:.1}): {e}"))?;
                seen += 1;
            }
        }
        Ok(self.tokens(&memory))
    }

    /// The frontier of an agent's planning grid over `memory`, the robot having stood on
    /// `visited`, with the agent's default grid and cluster size.
    pub fn frontier(&self, memory: &Memory, visited: &[[f32; 2]]) -> MapFrontier {
        let agent = AgentConfig::default();
        map_frontier(
            &memory.voxels,
            visited,
            &agent.grid,
            agent.min_frontier_cells,
        )
    }
}

/// FNV-1a over the tokens' centres and features, little-endian f32 bits: equal digests mean
/// equal maps, to the bit, with all but certainty.
pub fn digest(tokens: &StepTokens) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for x in tokens.centers.iter().flatten().chain(&tokens.features) {
        for b in x.to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}
