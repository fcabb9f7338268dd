//! Agents by kind, assembled from parts: the feature service a caller brings (the simulator's,
//! or features computed outside the engine), a fresh memory at the model's sizes, an explorer.

use std::sync::Arc;

use crate::backend::gpu::Gpu;
use crate::memory::{Memory, MemoryConfig};
use crate::model::Glam;
use crate::perception::Perception;
use crate::robot::FeatureService;
use crate::sim::{Homes, Simulator};
use crate::tokens::TokenHistory;

use super::{
    explore, AgentConfig, Explorer, GlamPredictor, NavAgent, NavError, NearestFrontier,
    OracleExplorer, OracleFrontier, OracleGoals, OracleMap, OracleRooms, Outputs, PlanningExpert,
    Predictor, RetrievalExplorer, Revealed, ValueFrontier,
};

/// The agents [`build_agent`] assembles: GLaM Nav and its ablations, the baselines, and the
/// oracles. Each is named on the command line, in run folders and in results as
/// [`AgentKind::name`] gives it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum AgentKind {
    /// GLaM Nav: the planning expert's one choice among the retrieved candidates and the
    /// frontiers, with both of GLaM's outputs, predicted map and waypoints.
    Glam,
    /// The same with the predicted map off.
    GlamWaypoints,
    /// The same with the waypoints off.
    GlamMap,
    /// The nearest frontier.
    Frontier,
    /// Frontiers by a value map, VLFM-style.
    Vlfm,
    /// Remembered candidates best-first, BSC-Nav-style (GLaM Nav without prediction).
    Retrieval,
    /// The geodesic way to the goal (the built-in simulator's).
    Oracle,
    /// The reachable frontier geodesically nearest the goal (the built-in simulator's).
    OracleFrontier,
    /// The reachable frontier with the most probability that the goal lies behind it, from
    /// the types of the rooms seen and the generator's tables (hard homes of the built-in
    /// simulator).
    OracleRooms,
    /// GLaM Nav's choice with the truth for the predicted map, the waypoint term off (the
    /// built-in simulator's scene, seen whole).
    OracleMap,
    /// The same with the best cosine of any revealed voxel in place of the mean's.
    OracleMapBest,
}

impl AgentKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Glam => "glam",
            Self::GlamWaypoints => "glam-waypoints",
            Self::GlamMap => "glam-map",
            Self::Frontier => "frontier",
            Self::Vlfm => "vlfm",
            Self::Retrieval => "retrieval",
            Self::Oracle => "oracle",
            Self::OracleFrontier => "oracle-frontier",
            Self::OracleRooms => "oracle-rooms",
            Self::OracleMap => "oracle-map",
            Self::OracleMapBest => "oracle-map-best",
        }
    }

    pub fn needs_model(self) -> bool {
        matches!(self, Self::Glam | Self::GlamWaypoints | Self::GlamMap)
    }
}

impl std::fmt::Display for AgentKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for AgentKind {
    type Err = NavError;

    fn from_str(s: &str) -> Result<Self, NavError> {
        let all = <Self as clap::ValueEnum>::value_variants();
        all.iter().copied().find(|k| k.name() == s).ok_or_else(|| {
            let names: Vec<_> = all.iter().map(|k| k.name()).collect();
            NavError::Agent(format!(
                "unknown agent {s:?}; the agents are {}",
                names.join(", ")
            ))
        })
    }
}

/// The memory's sizes for a model (D_f, H, N, token voxel), or the defaults without one (tokens
/// of the memory's voxels).
pub fn memory_sizes(glam: Option<&Glam>) -> (usize, usize, usize, f32) {
    glam.map_or((32, 4, 64, MemoryConfig::default().voxel_size), |g| {
        (g.config.d_f, g.config.h, g.config.n, g.config.token_size)
    })
}

fn explorer(
    kind: AgentKind,
    glam: &Option<Arc<Glam>>,
    sim: Option<&Simulator>,
) -> Result<Box<dyn Explorer>, NavError> {
    let expert = |predictor: Box<dyn Predictor>, outputs| {
        Ok(Box::new(PlanningExpert::new(kind.name(), predictor, outputs)) as Box<dyn Explorer>)
    };
    let model = |outputs| {
        let glam = glam
            .clone()
            .ok_or_else(|| NavError::Agent(format!("agent {kind} needs a model")))?;
        expert(Box::new(GlamPredictor::new(glam)), outputs)
    };
    let needs_sim = || {
        NavError::Agent(format!(
            "agent {kind} needs the built-in simulator, started on an episode"
        ))
    };
    match kind {
        AgentKind::Glam => model(Outputs::Both),
        AgentKind::GlamWaypoints => model(Outputs::Waypoints),
        AgentKind::GlamMap => model(Outputs::Map),
        AgentKind::Frontier => Ok(Box::new(NearestFrontier)),
        AgentKind::Vlfm => Ok(Box::<ValueFrontier>::default()),
        AgentKind::Retrieval => Ok(Box::<RetrievalExplorer>::default()),
        AgentKind::OracleMap | AgentKind::OracleMapBest => {
            let (d_f, _, _, token_size) = memory_sizes(glam.as_deref());
            let q = glam.as_ref().map_or(explore::QUERIES, |g| g.config.q);
            let revealed = if kind == AgentKind::OracleMap {
                Revealed::Mean
            } else {
                Revealed::Best
            };
            let truth = sim
                .and_then(|s| OracleMap::of(s, d_f, token_size, q, revealed))
                .ok_or_else(needs_sim)?;
            expert(Box::new(truth), Outputs::Map)
        }
        AgentKind::OracleRooms => {
            let scene = sim.and_then(Simulator::scene).ok_or_else(needs_sim)?;
            if scene.homes != Homes::Hard {
                return Err(NavError::Agent(format!(
                    "agent {kind} reads the hard homes' room-type tables; the episode is in {} homes",
                    scene.homes.name()
                )));
            }
            Ok(Box::new(
                sim.and_then(OracleRooms::of).ok_or_else(needs_sim)?,
            ))
        }
        AgentKind::Oracle | AgentKind::OracleFrontier => {
            let goals = sim.and_then(OracleGoals::of).ok_or_else(needs_sim)?;
            Ok(if kind == AgentKind::Oracle {
                Box::new(OracleExplorer { goals })
            } else {
                Box::new(OracleFrontier { goals })
            })
        }
    }
}

/// The agent `kind` with `service` for features, depth used up to `max_range` metres. `sim` is
/// needed by the oracle only (it reads the simulator's geodesics); with `fusion`, its memory
/// fuses the views' features on that GPU.
pub fn build_agent(
    kind: AgentKind,
    glam: &Option<Arc<Glam>>,
    service: Box<dyn FeatureService + Send>,
    max_range: f32,
    sim: Option<&Simulator>,
    fusion: Option<Arc<Gpu>>,
) -> Result<NavAgent, NavError> {
    let (model_d_f, h, n, token_size) = memory_sizes(glam.as_deref());
    // Without a model the memory takes the service's features, whatever their width.
    let d_f = if glam.is_some() {
        model_d_f
    } else {
        service.d_f()
    };
    let policy = glam
        .as_ref()
        .map(|g| g.config.token_policy())
        .unwrap_or_default();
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
        let mut memory = Memory::new(&MemoryConfig::default(), d_f);
        if let Some(gpu) = &fusion {
            memory.fuse_on(gpu.clone());
        }
        (memory, TokenHistory::new(h, n, token_size, d_f, policy))
    });
    Ok(NavAgent::new(
        AgentConfig::default(),
        perception,
        explorer(kind, glam, sim)?,
        new_memory,
    ))
}
