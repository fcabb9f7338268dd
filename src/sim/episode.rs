//! ObjectNav episodes: a scene seed, a start pose, a goal category with its instances, and the
//! geodesic distance from the start to the nearest success place. A success place is a free
//! cell within 1.0 m of a goal instance from which the instance is in sight. Episodes whose goal
//! cannot be reached are not generated. Sets are JSON files, reproducible from their seeds.

use std::path::Path;

use super::goal::GoalMap;
use super::grid::NavGrid;
use super::scene::{Homes, Scene, GOAL_CATEGORIES};
use super::walk::{shortest_walk, Body};
use super::SimError;
use crate::robot::Pose;
use crate::tensor::random::SplitMix;

/// The shortest start-to-goal geodesic distance of a generated episode (m), in easy and in
/// hard homes (where an episode is a search beyond the rooms next door). The hard homes' 12 m
/// is their calibration on the baselines and ceilings with the loop that finishes what it
/// finds (`docs/results/hard200-finish`).
const MIN_GEODESIC: f32 = 1.0;
const MIN_GEODESIC_HARD: f32 = 12.0;

#[derive(
    Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    Train,
    Val,
    Test,
}

impl Split {
    pub fn name(self) -> &'static str {
        match self {
            Self::Train => "train",
            Self::Val => "val",
            Self::Test => "test",
        }
    }

    /// Disjoint scene-seed ranges.
    pub fn scene_seeds(self) -> std::ops::Range<u64> {
        match self {
            Self::Train => 0..1_000_000,
            Self::Val => 1_000_000..1_100_000,
            Self::Test => 1_100_000..1_200_000,
        }
    }
}

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Episode {
    pub id: String,
    pub split: Split,
    pub scene_seed: u64,
    /// Which homes the scene seed makes (absent in easy-home files, which stay as they were).
    #[serde(default, skip_serializing_if = "Homes::is_easy")]
    pub homes: Homes,
    /// x, y (m) and yaw (radians).
    pub start: [f32; 3],
    pub goal: String,
    pub goal_instances: Vec<u32>,
    /// From the start to the nearest success place (m).
    pub geodesic_distance: f32,
}

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeSet {
    pub split: Split,
    #[serde(default, skip_serializing_if = "Homes::is_easy")]
    pub homes: Homes,
    pub seed: u64,
    pub episodes: Vec<Episode>,
}

/// `count` episodes of `split` among `homes`, the same for the same seed. Easy homes start
/// anywhere; hard homes start in a room drawn first among those without the goal, so that small
/// rooms start as often as large ones.
pub fn generate(
    split: Split,
    homes: Homes,
    count: usize,
    seed: u64,
    eye_height: f32,
) -> Vec<Episode> {
    let seeds = split.scene_seeds();
    let mut out = vec![];
    let mut attempt = 0u64;
    let stream = match homes {
        Homes::Easy => "episode",
        Homes::Hard => "hard episode",
    };
    while out.len() < count {
        let mut rng = SplitMix::named(seed ^ attempt.wrapping_mul(0x9e37_79b9), stream);
        attempt += 1;
        let scene_seed = seeds.start + rng.next_u64() % (seeds.end - seeds.start);
        let scene = Scene::generate(scene_seed, homes);
        let grid = NavGrid::new(&scene);
        let present: Vec<&str> = GOAL_CATEGORIES
            .iter()
            .copied()
            .filter(|c| scene.objects.iter().any(|o| o.category == *c))
            .collect();
        if present.is_empty() {
            continue;
        }
        let goal = present[rng.below(present.len())];
        let instances: Vec<u32> = scene
            .objects
            .iter()
            .filter(|o| o.category == goal)
            .map(|o| o.id)
            .collect();
        let map = GoalMap::new(&scene, &grid, &instances, eye_height);
        // A hard episode starts in a room that holds no instance of its goal: it is a search.
        let room = match homes {
            Homes::Easy => None,
            Homes::Hard => {
                let empty: Vec<usize> = (0..scene.rooms.len())
                    .filter(|&r| {
                        !scene
                            .objects
                            .iter()
                            .any(|o| o.category == goal && o.room == r)
                    })
                    .collect();
                if empty.is_empty() {
                    continue;
                }
                Some(empty[rng.below(empty.len())])
            }
        };
        let min = match homes {
            Homes::Easy => MIN_GEODESIC,
            Homes::Hard => MIN_GEODESIC_HARD,
        };
        let starts: Vec<usize> = (0..map.distance.len())
            .filter(|&c| map.distance[c].is_finite() && map.distance[c] >= min)
            .filter(|&c| {
                let p = grid.centre(c);
                room.is_none_or(|r| scene.room_at(p[0], p[1]) == Some(r))
            })
            .collect();
        if starts.is_empty() {
            continue;
        }
        let c = starts[rng.below(starts.len())];
        let p = grid.centre(c);
        let yaw = rng.range(-std::f32::consts::PI, std::f32::consts::PI);
        // A start from which the agent's own steps and turns reach no success place (a pocket
        // between furniture that only smaller steps leave) is no episode.
        let start = Pose {
            x: p[0],
            y: p[1],
            yaw,
        };
        if shortest_walk(&grid, &map, Body::default(), start).is_empty() {
            continue;
        }
        out.push(Episode {
            id: match homes {
                Homes::Easy => format!("{}-{}-{}", split.name(), seed, out.len()),
                Homes::Hard => format!("{}-hard-{}-{}", split.name(), seed, out.len()),
            },
            split,
            scene_seed,
            homes,
            start: [p[0], p[1], yaw],
            goal: goal.to_string(),
            goal_instances: instances,
            geodesic_distance: map.distance[c],
        });
    }
    out
}

impl EpisodeSet {
    pub fn save(&self, path: &Path) -> Result<(), SimError> {
        let text = serde_json::to_string_pretty(self).map_err(|e| SimError::file(path, e))?;
        std::fs::write(path, text).map_err(|e| SimError::file(path, e))
    }

    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|e| SimError::file(path, e))?;
        serde_json::from_str(&text).map_err(|e| SimError::file(path, e))
    }
}
