//! `glam.NavAgent`: GLaM Nav with the interface of Habitat's `habitat.Agent` (`reset()`,
//! `act(observations) -> action`). It needs nothing of the built-in simulator: the features come
//! with each observation, as a deployment's encoder or an external simulator computes them.

use std::path::PathBuf;
use std::sync::Arc;

use glam::memory::ProvidedFeatures;
use glam::nav::{build_agent, memory_sizes, Agent, NavAgent as Engine};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::value_error;
use crate::observation::{action_name, parse};

#[pyclass(module = "glam._glam", unsendable)]
pub struct NavAgent {
    agent: Engine,
    features: ProvidedFeatures,
    d_f: usize,
    goal: Option<String>,
}

#[pymethods]
impl NavAgent {
    /// `config`: `agent` ('glam', 'glam-waypoints', 'glam-map' or 'frontier'; default 'glam'),
    /// `backend` ('cpu', 'gpu', 'auto'; default 'auto'), `max_range` (metres of depth used;
    /// default 10). `model_dir` may be None for the frontier agent (D_f = 32 then).
    #[new]
    #[pyo3(signature = (model_dir = None, config = None))]
    fn new(model_dir: Option<PathBuf>, config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let get = |key: &str| -> PyResult<Option<Bound<'_, PyAny>>> {
            match config {
                Some(c) => Ok(c.get_item(key)?),
                None => Ok(None),
            }
        };
        if let Some(c) = config {
            for k in c.keys() {
                let k: String = k.extract()?;
                if !["agent", "backend", "max_range"].contains(&k.as_str()) {
                    return Err(PyValueError::new_err(format!(
                        "config: unknown key {k:?} (expected agent, backend, max_range)"
                    )));
                }
            }
        }
        let kind: String = get("agent")?
            .map(|v| v.extract())
            .transpose()?
            .unwrap_or_else(|| "glam".into());
        let backend: String = get("backend")?
            .map(|v| v.extract())
            .transpose()?
            .unwrap_or_else(|| "auto".into());
        let max_range: f32 = get("max_range")?
            .map(|v| v.extract())
            .transpose()?
            .unwrap_or(10.0);
        let glam = match &model_dir {
            Some(dir) => Some(Arc::new(crate::predictor::load(dir, &backend)?.0)),
            None => None,
        };
        let (d_f, ..) = memory_sizes(glam.as_deref());
        let features = ProvidedFeatures::new(d_f);
        let agent = build_agent(&kind, &glam, Box::new(features.clone()), max_range, None)
            .map_err(value_error)?;
        Ok(Self {
            agent,
            features,
            d_f,
            goal: None,
        })
    }

    /// Forgets the episode: the next `act` starts a new one (fresh memory) for its goal.
    fn reset(&mut self) {
        self.goal = None;
    }

    /// One step: the observation dict in, the action out ('move_forward', 'turn_left',
    /// 'turn_right' or 'stop').
    fn act(&mut self, observations: &Bound<'_, PyDict>) -> PyResult<&'static str> {
        let p = parse(observations, self.d_f)?;
        let goal = p.goal.ok_or_else(|| {
            PyValueError::new_err("observation has no 'goal' (the goal category as text)")
        })?;
        match &self.goal {
            Some(g) if *g == goal => {}
            Some(g) => return Err(PyValueError::new_err(format!(
                "goal: {goal:?}, but this episode's goal is {g:?} (call reset() between episodes)"
            ))),
            None => {
                let feature = p.goal_feature.ok_or_else(|| {
                    PyValueError::new_err(
                        "observation has no 'goal_feature' (the goal text's feature, [D_f])",
                    )
                })?;
                self.features.give_goal(feature).map_err(value_error)?;
                self.agent.reset(&goal).map_err(value_error)?;
                self.goal = Some(goal);
            }
        }
        self.features.give_frames(p.features).map_err(value_error)?;
        let action = self.agent.act(&p.obs).map_err(value_error)?;
        Ok(action_name(action))
    }

    /// The agent's memory, saved to `path` (load it with `glam.Memory.load`).
    fn save_memory(&self, path: PathBuf) -> PyResult<()> {
        self.agent.memory.save(&path).map_err(value_error)
    }
}
