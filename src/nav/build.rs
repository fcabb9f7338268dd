//! Agents by name, assembled from parts: the feature service a caller brings (the simulator's,
//! or features computed outside the engine), a fresh memory at the model's sizes, an explorer.

use std::sync::Arc;

use crate::memory::{FeatureService, Memory, TokenHistory};
use crate::model::Glam;
use crate::sim::Simulator;

use super::{
    AgentConfig, Explorer, GlamExplorer, GlamOutputs, NavAgent, NavError, NearestFrontier,
    OracleExplorer, Perception, RetrievalExplorer, ValueFrontier,
};

/// The agents [`build_agent`] knows.
pub const AGENTS: &str = "glam, glam-waypoints, glam-map, frontier, vlfm, retrieval, oracle";

/// The memory's sizes for a model (D_f, H, N, token voxel), or the defaults without one.
pub fn memory_sizes(glam: Option<&Glam>) -> (usize, usize, usize, f32) {
    glam.map_or((32, 4, 64, 0.1), |g| {
        (g.config.d_f, g.config.h, g.config.n, g.config.voxel_size)
    })
}

fn explorer(
    kind: &str,
    glam: &Option<Arc<Glam>>,
    sim: Option<&Simulator>,
) -> Result<Box<dyn Explorer>, NavError> {
    let model = |outputs| {
        glam.clone()
            .map(|g| Box::new(GlamExplorer::new(g, outputs)) as Box<dyn Explorer>)
            .ok_or_else(|| NavError::Agent(format!("agent {kind} needs a model")))
    };
    match kind {
        "glam" => model(GlamOutputs::Both),
        "glam-waypoints" => model(GlamOutputs::Waypoints),
        "glam-map" => model(GlamOutputs::Map),
        "frontier" => Ok(Box::new(NearestFrontier)),
        "vlfm" => Ok(Box::<ValueFrontier>::default()),
        "retrieval" => Ok(Box::<RetrievalExplorer>::default()),
        "oracle" => match sim.and_then(|s| s.goal().zip(s.grid())) {
            Some((goal, grid)) => Ok(Box::new(OracleExplorer {
                goal: goal.clone(),
                grid: grid.clone(),
            })),
            None => Err(NavError::Agent(
                "the oracle needs the built-in simulator, started on an episode".into(),
            )),
        },
        other => Err(NavError::Agent(format!(
            "unknown agent {other:?}; the agents are {AGENTS}"
        ))),
    }
}

/// The agent `kind` with `service` for features, depth used up to `max_range` metres. `sim` is
/// needed by the oracle only (it reads the simulator's geodesics).
pub fn build_agent(
    kind: &str,
    glam: &Option<Arc<Glam>>,
    service: Box<dyn FeatureService + Send>,
    max_range: f32,
    sim: Option<&Simulator>,
) -> Result<NavAgent, NavError> {
    let (d_f, h, n, vs) = memory_sizes(glam.as_deref());
    if service.d_f() != d_f {
        return Err(NavError::Agent(format!(
            "the feature service gives D_f = {}, the model takes {d_f}",
            service.d_f()
        )));
    }
    let perception = Perception {
        service,
        max_range,
        mask_stride: 4,
    };
    let new_memory = Box::new(move || {
        (
            Memory::new(vs, d_f, 0.5, 3, 1.0),
            TokenHistory::new(h, n, vs, d_f),
        )
    });
    Ok(NavAgent::new(
        AgentConfig::default(),
        perception,
        explorer(kind, glam, sim)?,
        new_memory,
    ))
}
