//! GLaM Nav: the loop (docs/nav.md) assembled from parts. Perception fuses real
//! observations into the memory; verification sends the robot to a goal landmark it has seen
//! and stops only with the goal in view; otherwise an exploration policy (GLaM, nearest
//! frontier, the ablations, an oracle) picks a subgoal that the planner and controller reach.

mod agent;
mod build;
mod check;
mod config;
mod expert;
mod explore;
mod oracle;
mod oracle_map;
mod oracle_rooms;
mod predict;
mod recorded_map;
mod retrieval;
mod revisit;
mod value_map;
mod votes;

pub use agent::{AgentState, Decision, Mode, NavAgent, Rejected, Rejection};
pub use build::{build_agent, memory_sizes, AgentKind};
pub(crate) use check::cosine;
pub use check::{look_alikes, Check, LookAlikeRule, Verdict};
pub use config::{unit, AgentConfig, PlaceScore, QUERY_RADIUS};
pub use expert::{choose, Asked, Outputs, PlanningExpert, Weights};
pub use explore::{path_length, ExploreContext, Explorer, NearestFrontier};
pub use oracle::{OracleExplorer, OracleFrontier, OracleGoals};
pub use oracle_map::{OracleMap, Revealed};
pub use oracle_rooms::OracleRooms;
pub use predict::{GlamPredictor, Prediction, Predictor};
pub use recorded_map::{digest, MapConfig, FULL_MAP_SPACING};
pub use retrieval::{Candidates, Reached, RetrievalExplorer};
pub use value_map::{ValueFrontier, ValueMap};
pub use votes::Tally;

pub use crate::perception::Timings;
use crate::robot::{Action, Observation};

#[derive(Debug, thiserror::Error)]
pub enum NavError {
    #[error(transparent)]
    Memory(#[from] crate::memory::MemoryError),
    #[error(transparent)]
    Feature(#[from] crate::robot::FeatureError),
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    #[error("{0}")]
    Agent(String),
}

/// An ObjectNav agent: told the goal at the start, it answers each observation with an action.
pub trait Agent {
    fn name(&self) -> String;
    fn reset(&mut self, goal: &str) -> Result<(), NavError>;
    fn act(&mut self, obs: &Observation) -> Result<Action, NavError>;
    fn timings(&self) -> Timings;
}
