//! The return demo: the agent explores to a first goal, its memory is saved, it is asked where
//! an object it saw on the way is, and it navigates back to that object from the saved memory.

use std::path::Path;

use crate::memory::{questions, Memory};
use crate::nav::{Agent, NavAgent, NavError};
use crate::robot::Environment;
use crate::sim::{Episode, EpisodeMetrics, GoalMap, SimConfig, Simulator};

use super::{EvalError, MakeAgent};

/// What the demo did.
#[derive(Clone, Debug)]
pub struct Demo {
    pub first: EpisodeMetrics,
    /// The question asked and the memory's answer.
    pub question: String,
    pub answer: String,
    /// The way back, as an episode of its own from where the first one ended.
    pub back: Episode,
    pub back_metrics: EpisodeMetrics,
}

fn drive(
    sim: &mut Simulator,
    agent: &mut NavAgent,
    episode: &Episode,
) -> Result<EpisodeMetrics, EvalError> {
    let err = |source| EvalError::Agent {
        episode: episode.id.clone(),
        source: Box::new(source),
    };
    let t = std::time::Instant::now();
    let mut obs = sim.reset(episode)?;
    while !obs.done {
        let a = agent.act(&obs).map_err(err)?;
        obs = sim.step(a)?;
    }
    let mut m = sim.metrics();
    m.ms_per_step = (t.elapsed().as_secs_f64() * 1e3 / f64::from(m.steps.max(1))) as f32;
    Ok(m)
}

/// Runs the demo on `episode`, saving the memory to `memory_file`. The object asked about is
/// the landmark of another goal category, seen at least twice on the way, farthest from where
/// the first search ended (at least 2 m away).
pub fn return_demo(
    make: &MakeAgent,
    episode: &Episode,
    config: SimConfig,
    memory_file: &Path,
) -> Result<Demo, EvalError> {
    let agent_err = |source: NavError| EvalError::Agent {
        episode: episode.id.clone(),
        source: Box::new(source),
    };
    let mut sim = Simulator::new(config);
    sim.reset(episode)?;
    let mut agent = make(&sim).map_err(agent_err)?;
    agent.reset(&episode.goal).map_err(agent_err)?;
    let first = drive(&mut sim, &mut agent, episode)?;
    agent
        .memory
        .save(memory_file)
        .map_err(|e| agent_err(e.into()))?;
    let memory = Memory::load(memory_file).map_err(|e| agent_err(e.into()))?;
    let pose = sim.pose().expect("the episode ran");
    let away = |c: [f32; 3]| (c[0] - pose.x).hypot(c[1] - pose.y);
    let seen = memory
        .landmarks
        .landmarks
        .iter()
        .filter(|l| {
            l.category != episode.goal
                && crate::sim::GOAL_CATEGORIES.contains(&l.category.as_str())
                && l.observations >= 2
                && away(l.centroid) >= 2.0
        })
        .max_by(|a, b| away(a.centroid).total_cmp(&away(b.centroid)))
        .ok_or_else(|| {
            agent_err(NavError::Agent(
                "no other goal object was seen at least 2 m from where the search ended".into(),
            ))
        })?;
    let category = seen.category.clone();
    let question = format!("where is the {category}?");
    let answer = questions::ask(&memory.landmarks, &question, [pose.x, pose.y, 0.0])
        .map_err(|e| agent_err(NavError::Agent(e)))?
        .text;
    let scene = sim.scene().expect("the episode ran");
    let grid = sim.grid().expect("the episode ran");
    let instances: Vec<u32> = scene
        .objects
        .iter()
        .filter(|o| o.category == category)
        .map(|o| o.id)
        .collect();
    let goal = GoalMap::new(scene, grid, &instances, config.rig.camera_height);
    let back = Episode {
        id: format!("{}-back", episode.id),
        split: episode.split,
        scene_seed: episode.scene_seed,
        homes: episode.homes,
        start: [pose.x, pose.y, pose.yaw],
        goal: category.clone(),
        geodesic_distance: goal.distance_at(grid, pose.x, pose.y),
        goal_instances: instances,
    };
    agent.resume(&category, memory).map_err(agent_err)?;
    let back_metrics = drive(&mut sim, &mut agent, &back)?;
    Ok(Demo {
        first,
        question,
        answer,
        back,
        back_metrics,
    })
}
