//! The spatiotemporal memory (docs/design.md section 5, steps 2-4): voxel
//! fusion of perception's back-projected views into a sparse voxel map with occupancy, landmarks, the place graph, spatial questions,
//! map tokens for GLaM, and save/load.

mod config;
mod error;
mod fusion;
mod landmarks;
mod places;
pub mod questions;
mod render;
mod retrieval;
mod store;
mod voxels;

use crate::perception::{DepthView, Detection, Fuse};

pub use config::MemoryConfig;
pub use error::MemoryError;
pub use fusion::{Fusion, Segments};
pub use landmarks::{same_category, Landmark, LandmarkMemory, LandmarkUpdate, SURFACE_CELL};
pub use places::{line_of_sight, Place, PlaceGraph};
pub use retrieval::{retrieve, Candidate, Retrieval};
pub use voxels::{Occupancy, Voxel, VoxelMap};

/// The whole memory: voxels, landmarks and the place graph, saved and loaded together.
#[derive(Clone, Debug)]
pub struct Memory {
    pub voxels: VoxelMap,
    pub landmarks: LandmarkMemory,
    pub places: PlaceGraph,
    /// The last observation's fusion, emptied and reused by the next so that an update in the
    /// steady state allocates nothing for its points; not part of what the memory holds.
    update: Fusion,
    /// The device that sums the features of each update, when there is one
    /// ([`Memory::fuse_on`]).
    gpu: Option<std::sync::Arc<crate::backend::gpu::Gpu>>,
    /// The 5 cm cell the latest observation was made from: observations from the same place
    /// count a landmark's misses once (not part of what the memory holds).
    observed_from: Option<[i32; 2]>,
}

impl PartialEq for Memory {
    fn eq(&self, other: &Self) -> bool {
        (&self.voxels, &self.landmarks, &self.places)
            == (&other.voxels, &other.landmarks, &other.places)
    }
}

impl Memory {
    /// An empty memory of `config`'s sizes, its voxels holding `d_f` features.
    pub fn new(config: &MemoryConfig, d_f: usize) -> Self {
        Self::from_parts(
            VoxelMap::new(config.voxel_size, d_f),
            LandmarkMemory::new(config.merge_distance, 0.5, config.miss_limit),
            PlaceGraph::new(config.place_spacing),
        )
    }

    /// A memory of these voxels, landmarks and places, as `Memory::load` reads them.
    pub fn from_parts(voxels: VoxelMap, landmarks: LandmarkMemory, places: PlaceGraph) -> Self {
        Self {
            update: voxels.fusion(),
            voxels,
            landmarks,
            places,
            gpu: None,
            observed_from: None,
        }
    }

    /// Fuses every later observation's features on `gpu` (`shaders/voxel_fusion.wgsl`): the
    /// voxels, counts and rays are found here as before, the per-voxel sums made there. The
    /// counts and occupancy are the CPU's exactly; the features agree to rounding (the kernel
    /// adds a run of equal features point by point, the CPU as one product).
    pub fn fuse_on(&mut self, gpu: std::sync::Arc<crate::backend::gpu::Gpu>) {
        self.update.defer_sums(true);
        self.gpu = Some(gpu);
    }

    /// One observation at update `step`: the views back-projected and fused into the voxels,
    /// the detections into the landmarks (a landmark counts as missed when its centre projects
    /// inside a view and nothing nearer stands in front of it, once per place observed from),
    /// and the robot's position into the place graph. Returns how many pixels were skipped for
    /// invalid depth.
    pub fn observe(
        &mut self,
        views: &[DepthView],
        detections: &[Detection],
        robot_to_world: &nalgebra::Isometry3<f32>,
        step: u64,
        max_range: f32,
    ) -> Result<usize, MemoryError> {
        let fusion = &mut self.update;
        fusion.clear();
        for v in views {
            fusion.add_view(v, robot_to_world, max_range)?;
        }
        if let Some(gpu) = &self.gpu {
            fusion.sum_on(gpu)?;
        }
        // Nothing non-finite goes into the memory.
        fusion.check_finite(views)?;
        self.voxels.integrate(fusion, step);
        // Turning on the spot, the views (all around the robot) see what they saw, and a
        // detector's errors there are those it made before: a miss from the same place is
        // counted once, or three of them dropped a goal the robot stood next to.
        let t = robot_to_world.translation.vector;
        let from = [t.x, t.y].map(|v| (v / 0.05).floor() as i32);
        let moved = self.observed_from.replace(from) != Some(from);
        let visible =
            |c: [f32; 3]| moved && views.iter().any(|v| sees(v, robot_to_world, c, max_range));
        let update = self.landmarks.observe(detections, visible, step);
        let seen: Vec<u64> = update.added.iter().chain(&update.fused).copied().collect();
        self.places
            .visit([t.x, t.y, t.z], &seen, step, &self.voxels);
        Ok(fusion.skipped)
    }
}

impl Fuse for Memory {
    type Error = MemoryError;

    fn fuse(
        &mut self,
        views: &[DepthView],
        detections: &[Detection],
        robot_to_world: &nalgebra::Isometry3<f32>,
        step: u64,
        max_range: f32,
    ) -> Result<(), MemoryError> {
        self.observe(views, detections, robot_to_world, step, max_range)
            .map(|_| ())
    }
}

/// Whether world point `c` projects inside `view` within range and is not behind the surface
/// the view measured at that pixel (0.2 m of slack).
fn sees(
    view: &DepthView,
    robot_to_world: &nalgebra::Isometry3<f32>,
    c: [f32; 3],
    max_range: f32,
) -> bool {
    let cam =
        (robot_to_world * view.camera_to_robot).inverse() * nalgebra::Point3::new(c[0], c[1], c[2]);
    let k = &view.intrinsics;
    if cam.z <= 0.0 || cam.z > max_range {
        return false;
    }
    let (u, v) = (
        (k.fx * cam.x / cam.z + k.cx).round(),
        (k.fy * cam.y / cam.z + k.cy).round(),
    );
    if u < 0.0 || v < 0.0 || u >= k.width as f32 || v >= k.height as f32 {
        return false;
    }
    let d = view.depth[v as usize * k.width + u as usize];
    !(d.is_finite() && d > 0.0 && d + 0.2 < cam.z)
}
