//! A built-in ObjectNav simulator behind the robot interface ([`crate::robot::Environment`]): procedural apartments and
//! offices, four RGB-D views with instance ids and synthetic features, a simulated detector,
//! Habitat's agent (radius 0.18 m, forward 0.25 m, turns of 30 degrees, STOP, no sliding, 500
//! steps), episodes with geodesic distances, the metrics of docs/design.md section 6, and the
//! shortest-path expert.

mod detector;
mod env;
mod episode;
mod expert;
mod features;
mod goal;
mod grid;
mod hard_homes;
mod homes;
mod metrics;
mod motion;
mod picture;
mod scene;
mod semantics;
mod views;
mod walk;

use std::path::{Path, PathBuf};

pub use detector::{detect, DetectorConfig};
pub use env::{SimConfig, Simulator};
pub use episode::{generate, Episode, EpisodeSet, Split};
pub use expert::{expert_action, expert_walk};
pub use features::SyntheticFeatures;
pub use goal::{sees, GoalMap, SUCCESS_DISTANCE};
pub use grid::{NavGrid, AGENT_RADIUS, CELL};
pub use metrics::{write_results, EpisodeMetrics, Estimate, Summary};
pub(crate) use motion::wrap;
pub use picture::{episode_png, views_png};
pub use scene::{
    Box3, Hit, Homes, Object, Room, RoomType, Scene, GOAL_CATEGORIES, ROOM_SURFACES, WALL_HEIGHT,
};
pub use semantics::{
    affinity, bathrooms, goal_probability, CONFUSIONS, LOOK_ALIKES, LOOK_ALIKE_COSINE,
    LOOK_ALIKE_SPREAD, OTHER_ROOMS, ROOM_TYPES,
};
pub use views::{Rig, VIEW_NAMES};

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
    #[error("episode {episode}: {reason}")]
    Episode { episode: String, reason: String },
}

impl SimError {
    pub(crate) fn file(path: &Path, e: impl std::fmt::Display) -> Self {
        Self::File {
            path: path.to_path_buf(),
            reason: e.to_string(),
        }
    }
}
