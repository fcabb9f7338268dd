//! The built-in simulator behind the robot interface's [`Environment`].

use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard};

use crate::robot::{Action, Environment, Observation, Pose};
use crate::tensor::random::SplitMix;

use super::detector::{detect, DetectorConfig};
use super::episode::Episode;
use super::goal::{sees, GoalMap};
use super::grid::NavGrid;
use super::metrics::EpisodeMetrics;
use super::motion::{forward_on, wrap, FORWARD, TURN_DEGREES};
use super::views::Rig;
use super::walk::Plan;
use super::{Homes, Scene, SimError};

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimConfig {
    pub rig: Rig,
    pub detector: DetectorConfig,
    pub max_steps: u32,
    pub forward: f32,
    pub turn_degrees: f32,
    /// Render frames and detections (off for agents that need none, like the expert).
    pub observe: bool,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            rig: Rig::default(),
            detector: DetectorConfig::default(),
            max_steps: 500,
            forward: FORWARD,
            turn_degrees: TURN_DEGREES,
            observe: true,
        }
    }
}

struct Run {
    episode: Episode,
    goal: GoalMap,
    pose: Pose,
    path: Vec<[f32; 2]>,
    path_length: f32,
    collisions: u32,
    steps: u32,
    stopped: bool,
    first_target: Option<f32>,
    /// The expert's walk, kept between its calls (a mutex keeps the simulator `Sync`).
    expert: Mutex<Plan>,
}

pub struct Simulator {
    pub config: SimConfig,
    scenes: HashMap<(u64, Homes), Arc<(Scene, NavGrid)>>,
    world: Option<Arc<(Scene, NavGrid)>>,
    run: Option<Run>,
}

impl Simulator {
    pub fn new(config: SimConfig) -> Self {
        Self {
            config,
            scenes: HashMap::new(),
            world: None,
            run: None,
        }
    }

    /// Runs episodes in a given scene rather than the one their seed makes.
    pub fn with_scene(config: SimConfig, scene: Scene) -> Self {
        let mut s = Self::new(config);
        let grid = NavGrid::new(&scene);
        s.scenes
            .insert((scene.seed, scene.homes), Arc::new((scene, grid)));
        s
    }

    fn world(&self) -> &(Scene, NavGrid) {
        self.world.as_deref().expect("reset before use")
    }

    /// The current scene (after a reset).
    pub fn scene(&self) -> Option<&Scene> {
        self.world.as_deref().map(|w| &w.0)
    }

    pub fn grid(&self) -> Option<&NavGrid> {
        self.world.as_deref().map(|w| &w.1)
    }

    /// The episode of the latest reset.
    pub fn episode(&self) -> Option<&Episode> {
        self.run.as_ref().map(|r| &r.episode)
    }

    pub fn goal(&self) -> Option<&GoalMap> {
        self.run.as_ref().map(|r| &r.goal)
    }

    pub fn pose(&self) -> Option<Pose> {
        self.run.as_ref().map(|r| r.pose)
    }

    /// The expert's plan for the current episode.
    pub(super) fn expert_plan(&self) -> MutexGuard<'_, Plan> {
        let run = self.run.as_ref().expect("reset before use");
        run.expert.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The positions walked so far, from the start.
    pub fn path(&self) -> &[[f32; 2]] {
        self.run.as_ref().map_or(&[], |r| &r.path)
    }

    /// Where a forward step from `pose` ends, or None if it is blocked: the agent's centre must
    /// stay on free cells at every 5 cm of the way.
    pub fn forward_from(&self, pose: &Pose) -> Option<Pose> {
        forward_on(&self.world().1, pose, self.config.forward)
    }

    /// Whether a goal instance is in sight from where the robot stands (any heading).
    pub fn goal_in_sight(&self) -> bool {
        let eye = self.config.rig.camera_height;
        let (Some(run), Some(scene)) = (self.run.as_ref(), self.scene()) else {
            return false;
        };
        run.episode
            .goal_instances
            .iter()
            .any(|&id| sees(scene, [run.pose.x, run.pose.y, eye], id))
    }

    /// Whether the robot stands on a success place.
    pub fn at_goal(&self) -> bool {
        let (Some(run), Some(grid)) = (self.run.as_ref(), self.grid()) else {
            return false;
        };
        grid.cell(run.pose.x, run.pose.y)
            .is_some_and(|c| run.goal.success[c])
    }

    /// Records the path length when a goal instance first comes in sight.
    fn note_sight(&mut self) {
        if self.run.as_ref().is_some_and(|r| r.first_target.is_none()) && self.goal_in_sight() {
            let run = self.run.as_mut().expect("checked above");
            run.first_target = Some(run.path_length);
        }
    }

    fn observation(&self, collided: bool) -> Observation {
        let run = self.run.as_ref().expect("reset before use");
        let scene = &self.world().0;
        let (frames, detections) = if self.config.observe {
            let frames = self.config.rig.render(scene, &run.pose);
            let mut rng = SplitMix::named(u64::from(run.steps), &run.episode.id);
            let d = detect(scene, &run.pose, &frames, &self.config.detector, &mut rng);
            (frames, d)
        } else {
            (vec![], vec![])
        };
        Observation {
            step: run.steps,
            pose: run.pose,
            robot_to_world: run.pose.robot_to_world(),
            frames,
            detections,
            collided,
            done: run.stopped || run.steps >= self.config.max_steps,
        }
    }

    /// The episode's metrics so far (docs/design.md section 6), from what the simulator knows and
    /// the agent does not.
    pub fn metrics(&self) -> EpisodeMetrics {
        let Some(run) = &self.run else {
            return EpisodeMetrics::default();
        };
        let grid = &self.world().1;
        let at_goal = self.at_goal();
        let success = run.stopped && at_goal;
        let d0 = run.episode.geodesic_distance;
        EpisodeMetrics {
            episode: run.episode.id.clone(),
            goal: run.episode.goal.clone(),
            success,
            spl: if success {
                d0 / d0.max(run.path_length)
            } else {
                0.0
            },
            distance_to_goal: run.goal.distance_at(grid, run.pose.x, run.pose.y),
            geodesic_distance: d0,
            path_length: run.path_length,
            path_to_first_target: run.first_target,
            collisions: run.collisions,
            steps: run.steps,
            false_stop: run.stopped && !at_goal,
            timeout: !run.stopped && run.steps >= self.config.max_steps,
            ms_per_step: 0.0,
        }
    }
}

impl Environment for Simulator {
    type Episode = Episode;
    type Error = SimError;

    fn reset(&mut self, episode: &Episode) -> Result<Observation, SimError> {
        let err = |reason: String| SimError::Episode {
            episode: episode.id.clone(),
            reason,
        };
        let world = self
            .scenes
            .entry((episode.scene_seed, episode.homes))
            .or_insert_with(|| {
                let scene = Scene::generate(episode.scene_seed, episode.homes);
                let grid = NavGrid::new(&scene);
                Arc::new((scene, grid))
            })
            .clone();
        let (scene, grid) = &*world;
        for &id in &episode.goal_instances {
            match scene.object(id) {
                Some(o) if o.category == episode.goal => {}
                Some(o) => {
                    return Err(err(format!(
                        "instance {id} is a {}, not a {}",
                        o.category, episode.goal
                    )))
                }
                None => return Err(err(format!("the scene has no instance {id}"))),
            }
        }
        let [x, y, yaw] = episode.start;
        if !grid.is_free(x, y) {
            return Err(err(format!("the start ({x}, {y}) is not free")));
        }
        let goal = GoalMap::new(
            scene,
            grid,
            &episode.goal_instances,
            self.config.rig.camera_height,
        );
        self.world = Some(world);
        self.run = Some(Run {
            episode: episode.clone(),
            goal,
            pose: Pose { x, y, yaw },
            path: vec![[x, y]],
            path_length: 0.0,
            collisions: 0,
            steps: 0,
            stopped: false,
            first_target: None,
            expert: Mutex::default(),
        });
        self.note_sight();
        Ok(self.observation(false))
    }

    fn step(&mut self, action: Action) -> Result<Observation, SimError> {
        let max = self.config.max_steps;
        let next = match self.run.as_ref() {
            None => {
                return Err(SimError::Episode {
                    episode: "-".into(),
                    reason: "step before reset".into(),
                })
            }
            Some(r) if r.stopped || r.steps >= max => {
                return Err(SimError::Episode {
                    episode: r.episode.id.clone(),
                    reason: "the episode is over".into(),
                })
            }
            Some(r) if action == Action::Forward => self.forward_from(&r.pose),
            Some(_) => None,
        };
        let turn = self.config.turn_degrees.to_radians();
        let run = self.run.as_mut().expect("checked above");
        run.steps += 1;
        let mut collided = false;
        match action {
            Action::Forward => match next {
                Some(p) => {
                    run.path_length += self.config.forward;
                    run.pose = p;
                    run.path.push([p.x, p.y]);
                }
                None => {
                    collided = true;
                    run.collisions += 1;
                }
            },
            Action::TurnLeft => run.pose.yaw = wrap(run.pose.yaw + turn),
            Action::TurnRight => run.pose.yaw = wrap(run.pose.yaw - turn),
            Action::Stop => run.stopped = true,
        }
        self.note_sight();
        Ok(self.observation(collided))
    }
}
