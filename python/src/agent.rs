//! `glam.NavAgent`: GLaM Nav with the interface of Habitat's `habitat.Agent` (`reset()`,
//! `act(observations) -> action`). It needs nothing of the built-in simulator: the features come
//! with each observation, as a deployment's encoder or an external simulator computes them.

use std::path::PathBuf;
use std::sync::Arc;

use glam_engine::nav::{
    build_agent, memory_sizes, Agent, AgentConfig, AgentKind, NavAgent as Engine, PlaceScore,
    Timings,
};
use glam_engine::model::FeatureSource;
use glam_engine::robot::{FeatureService, ProvidedFeatures};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};

use crate::arrays::value_error;
use crate::observation::{action_name, parse};

/// The config keys that choose the agent and its perception.
const KEYS: [&str; 5] = ["agent", "backend", "precision", "max_range", "features"];

/// The config keys of `glam_engine::nav::AgentConfig`'s fields, in its order.
const SETTINGS: [&str; 29] = [
    "replan_every",
    "history_every",
    "stop_radius",
    "verify_confidence",
    "verify_observations",
    "confirm_range",
    "check_similarity",
    "look_alike_margin",
    "look_alike_votes",
    "look_alike_per_vote",
    "keep_confidence",
    "cell",
    "body",
    "radius",
    "min_frontier_cells",
    "eye_height",
    "blocked_steps",
    "turn_limit",
    "revisit_distance",
    "candidate_margin",
    "waypoint_weight",
    "path_weight",
    "switch_margin",
    "query_radius",
    "query_decay",
    "place_spacing",
    "place_reach",
    "place_weight",
    "place_score",
];

#[pyclass(module = "glam._glam", unsendable)]
pub struct NavAgent {
    agent: Engine,
    /// The features handed in with each observation; None where the agent runs its encoder.
    features: Option<ProvidedFeatures>,
    /// `config['features']`: 'provided', or the encoder it runs ('siglip:DIR', 'clip:DIR').
    source: String,
    d_f: usize,
    goal: Option<String>,
    kind: String,
    backend: String,
    precision: String,
    /// Steps of the current episode, and the engine's timings when it began: the engine sums
    /// its timings over the agent's life, `timings()` averages them over the episode.
    steps: u64,
    start: Timings,
}

/// `v` as a number for `key`: a ValueError naming the key for anything else (a bool included,
/// which Python would otherwise take as 0 or 1).
fn number<'py, T: for<'a> FromPyObject<'a, 'py>>(key: &str, v: &Bound<'py, PyAny>) -> PyResult<T> {
    let bad = || PyValueError::new_err(format!("config: {key}: expected a number, found {v:?}"));
    if v.is_instance_of::<PyBool>() {
        return Err(bad());
    }
    v.extract::<T>().map_err(|_| bad())
}

/// A count for `key`, at least `min`.
fn count<T: TryFrom<u64>>(key: &str, v: &Bound<'_, PyAny>, min: u64) -> PyResult<T> {
    let n: u64 = number(key, v).map_err(|_| {
        PyValueError::new_err(format!(
            "config: {key}: expected an integer >= {min}, found {v:?}"
        ))
    })?;
    if n < min {
        return Err(PyValueError::new_err(format!(
            "config: {key}: {n}, expected an integer >= {min}"
        )));
    }
    T::try_from(n).map_err(|_| PyValueError::new_err(format!("config: {key}: {n} is too large")))
}

/// A finite real for `key` that `ok` accepts (`what` says which).
fn real(key: &str, v: &Bound<'_, PyAny>, ok: fn(f32) -> bool, what: &str) -> PyResult<f32> {
    let x = number::<f64>(key, v)? as f32;
    if !x.is_finite() || !ok(x) {
        return Err(PyValueError::new_err(format!(
            "config: {key}: {x}, expected {what}"
        )));
    }
    Ok(x)
}

fn positive(x: f32) -> bool {
    x > 0.0
}

fn non_negative(x: f32) -> bool {
    x >= 0.0
}

fn unit(x: f32) -> bool {
    (0.0..=1.0).contains(&x)
}

fn cosine(x: f32) -> bool {
    (-1.0..=1.0).contains(&x)
}

/// The body's height band: [low, high] metres, 0 <= low < high.
fn band(v: &Bound<'_, PyAny>) -> PyResult<[f32; 2]> {
    let bad = || {
        PyValueError::new_err(format!(
            "config: body: expected [low, high] metres with 0 <= low < high, found {v:?}"
        ))
    };
    let xs: Vec<f64> = v.extract().map_err(|_| bad())?;
    match xs[..] {
        [lo, hi] if lo >= 0.0 && lo < hi && hi.is_finite() => Ok([lo as f32, hi as f32]),
        _ => Err(bad()),
    }
}

/// How a place scores: "cosine", "dot" or "expected".
fn place_score(v: &Bound<'_, PyAny>) -> PyResult<PlaceScore> {
    match v.extract::<String>().ok().as_deref() {
        Some("cosine") => Ok(PlaceScore::Cosine),
        Some("dot") => Ok(PlaceScore::Dot),
        Some("expected") => Ok(PlaceScore::Expected),
        _ => Err(PyValueError::new_err(format!(
            "config: place_score: expected \"cosine\", \"dot\" or \"expected\", found {v:?}"
        ))),
    }
}

/// Sets the agent setting `key` (one of SETTINGS) from `v`, checked for its domain.
fn set(c: &mut AgentConfig, key: &str, v: &Bound<'_, PyAny>) -> PyResult<()> {
    match key {
        "replan_every" => c.replan_every = count(key, v, 1)?,
        "history_every" => c.history_every = count(key, v, 1)?,
        "stop_radius" => c.stop_radius = real(key, v, positive, "> 0 metres")?,
        "verify_confidence" => c.verify_confidence = real(key, v, unit, "a value in [0, 1]")?,
        "verify_observations" => c.verify_observations = count(key, v, 1)?,
        "confirm_range" => c.confirm_range = real(key, v, positive, "> 0 metres")?,
        "check_similarity" => c.check_similarity = real(key, v, cosine, "a cosine in [-1, 1]")?,
        "look_alike_margin" => {
            c.look_alike_margin = real(key, v, non_negative, "a cosine margin >= 0")?;
        }
        "look_alike_votes" => c.look_alike_votes = count(key, v, 1)?,
        "look_alike_per_vote" => {
            c.look_alike_per_vote = real(key, v, non_negative, "a cosine margin >= 0")?;
        }
        "keep_confidence" => c.keep_confidence = real(key, v, unit, "a value in [0, 1]")?,
        "cell" => c.grid.cell = real(key, v, positive, "> 0 metres")?,
        "body" => c.grid.body = band(v)?,
        "radius" => c.grid.radius = real(key, v, non_negative, ">= 0 metres")?,
        "min_frontier_cells" => c.min_frontier_cells = count(key, v, 1)?,
        "eye_height" => c.eye_height = real(key, v, positive, "> 0 metres")?,
        // 0 is allowed: what a step collided with is then never kept blocked.
        "blocked_steps" => c.blocked_steps = count(key, v, 0)?,
        "turn_limit" => c.turn_limit = count(key, v, 1)?,
        "revisit_distance" => c.revisit_distance = real(key, v, non_negative, ">= 0 metres")?,
        "candidate_margin" => c.candidate_margin = real(key, v, |_| true, "a finite number")?,
        "waypoint_weight" => c.waypoint_weight = real(key, v, non_negative, ">= 0 per metre")?,
        "path_weight" => c.path_weight = real(key, v, non_negative, ">= 0 per metre")?,
        "switch_margin" => c.switch_margin = real(key, v, non_negative, ">= 0")?,
        "query_radius" => c.query_radius = real(key, v, positive, "> 0 metres")?,
        "query_decay" => c.query_decay = real(key, v, non_negative, ">= 0 per metre")?,
        "place_spacing" => c.place_spacing = real(key, v, non_negative, ">= 0 metres (0: off)")?,
        "place_reach" => c.place_reach = real(key, v, positive, "> 0 metres")?,
        "place_weight" => c.place_weight = real(key, v, non_negative, ">= 0 per metre")?,
        "place_score" => c.place_score = place_score(v)?,
        _ => unreachable!("set() is called with SETTINGS only"),
    }
    Ok(())
}

/// `x` as the Python float of its shortest decimal form (0.95, not 0.949999988), so that a
/// setting reads back as it was written.
fn short(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

/// The settings as the dict `config()` returns, keyed as SETTINGS.
fn settings<'py>(d: &Bound<'py, PyDict>, c: &AgentConfig) -> PyResult<()> {
    d.set_item("replan_every", c.replan_every)?;
    d.set_item("history_every", c.history_every)?;
    d.set_item("stop_radius", short(c.stop_radius))?;
    d.set_item("verify_confidence", short(c.verify_confidence))?;
    d.set_item("verify_observations", c.verify_observations)?;
    d.set_item("confirm_range", short(c.confirm_range))?;
    d.set_item("check_similarity", short(c.check_similarity))?;
    d.set_item("look_alike_margin", short(c.look_alike_margin))?;
    d.set_item("look_alike_votes", c.look_alike_votes)?;
    d.set_item("look_alike_per_vote", short(c.look_alike_per_vote))?;
    d.set_item("keep_confidence", short(c.keep_confidence))?;
    d.set_item("cell", short(c.grid.cell))?;
    d.set_item("body", c.grid.body.map(short).to_vec())?;
    d.set_item("radius", short(c.grid.radius))?;
    d.set_item("min_frontier_cells", c.min_frontier_cells)?;
    d.set_item("eye_height", short(c.eye_height))?;
    d.set_item("blocked_steps", c.blocked_steps)?;
    d.set_item("turn_limit", c.turn_limit)?;
    d.set_item("revisit_distance", short(c.revisit_distance))?;
    d.set_item("candidate_margin", short(c.candidate_margin))?;
    d.set_item("waypoint_weight", short(c.waypoint_weight))?;
    d.set_item("path_weight", short(c.path_weight))?;
    d.set_item("switch_margin", short(c.switch_margin))?;
    d.set_item("query_radius", short(c.query_radius))?;
    d.set_item("query_decay", short(c.query_decay))?;
    d.set_item("place_spacing", short(c.place_spacing))?;
    d.set_item("place_reach", short(c.place_reach))?;
    d.set_item("place_weight", short(c.place_weight))?;
    let score = match c.place_score {
        PlaceScore::Cosine => "cosine",
        PlaceScore::Dot => "dot",
        PlaceScore::Expected => "expected",
    };
    d.set_item("place_score", score)?;
    Ok(())
}

/// The config's unknown keys refused, naming the key and the accepted ones.
fn check_keys(config: &Bound<'_, PyDict>) -> PyResult<()> {
    for k in config.keys() {
        let k: String = k
            .extract()
            .map_err(|_| PyValueError::new_err(format!("config: key {k:?} is not a string")))?;
        if !KEYS.contains(&k.as_str()) && !SETTINGS.contains(&k.as_str()) {
            return Err(PyValueError::new_err(format!(
                "config: unknown key {k:?} (expected {}, {})",
                KEYS.join(", "),
                SETTINGS.join(", ")
            )));
        }
    }
    Ok(())
}

/// `config[key]` as text, or `default`.
fn text(config: Option<&Bound<'_, PyDict>>, key: &str, default: &str) -> PyResult<String> {
    match config.map(|c| c.get_item(key)).transpose()?.flatten() {
        Some(v) => v
            .extract()
            .map_err(|_| PyValueError::new_err(format!("config: {key}: expected a string"))),
        None => Ok(default.into()),
    }
}

#[pymethods]
impl NavAgent {
    /// `config`: `agent` (one of glam_engine::nav::AgentKind but the oracles; default 'glam'), `backend`
    /// ('cpu', 'gpu', 'auto'; default 'auto'), `max_range` (metres of depth used; default 10),
    /// `features` ('provided', the default: handed in with each observation; or 'siglip:DIR' /
    /// 'clip:DIR', an encoder the agent runs on the observation's `rgb`, on `backend`),
    /// and any setting of glam_engine::nav::AgentConfig by its name (see the package's docstring).
    /// `model_dir` may be None for the agents without a model (D_f = 32 then).
    #[new]
    #[pyo3(signature = (model_dir = None, config = None))]
    fn new(model_dir: Option<PathBuf>, config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        if let Some(c) = config {
            check_keys(c)?;
        }
        let kind = text(config, "agent", "glam")?;
        let backend = text(config, "backend", "auto")?;
        let precision = text(config, "precision", "f32")?;
        // Checked here too: without a model nothing else reads it.
        if !["cpu", "gpu", "auto"].contains(&backend.as_str()) {
            return Err(PyValueError::new_err(format!(
                "config: backend {backend:?}: expected 'cpu', 'gpu' or 'auto'"
            )));
        }
        if !["f32", "bf16"].contains(&precision.as_str()) {
            return Err(PyValueError::new_err(format!(
                "config: precision {precision:?}: expected 'f32' or 'bf16'"
            )));
        }
        let max_range = match config
            .map(|c| c.get_item("max_range"))
            .transpose()?
            .flatten()
        {
            Some(v) => real("max_range", &v, positive, "> 0 metres")?,
            None => 10.0,
        };
        let glam = match &model_dir {
            Some(dir) => Some(Arc::new(
                crate::predictor::load(dir, &backend, &precision)?.0,
            )),
            None => None,
        };
        let source = text(config, "features", "provided")?;
        let (features, service): (_, Box<dyn FeatureService + Send>) = match source.as_str() {
            "provided" => {
                let (d_f, ..) = memory_sizes(glam.as_deref());
                let p = ProvidedFeatures::new(d_f);
                (Some(p.clone()), Box::new(p))
            }
            s => match FeatureSource::parse(s) {
                Ok(FeatureSource::Encoder { family, dir }) => {
                    let enc = crate::encoder::load(&dir, Some(family), &backend)?;
                    (None, enc.service())
                }
                _ => {
                    return Err(PyValueError::new_err(format!(
                        "config: features {s:?}: expected 'provided', 'siglip:DIR' or 'clip:DIR'"
                    )))
                }
            },
        };
        let d_f = service.d_f();
        if let Some(g) = &glam {
            if g.config.d_f != d_f {
                return Err(PyValueError::new_err(format!(
                    "config: features {source:?} gives D_f = {d_f}, the model takes {}",
                    g.config.d_f
                )));
            }
        }
        let agent_kind: AgentKind = kind.parse().map_err(value_error)?;
        let mut agent = build_agent(
            agent_kind,
            &glam,
            service,
            max_range,
            None,
            None,
        )
        .map_err(value_error)?;
        if let Some(c) = config {
            for key in SETTINGS {
                if let Some(v) = c.get_item(key)? {
                    set(&mut agent.config, key, &v)?;
                }
            }
        }
        Ok(Self {
            agent,
            features,
            source,
            d_f,
            goal: None,
            kind,
            backend,
            precision,
            steps: 0,
            start: Timings::default(),
        })
    }

    /// Forgets the episode: the next `act` starts a new one (fresh memory) for its goal.
    fn reset(&mut self) {
        self.goal = None;
    }

    /// One step: the observation dict in, the action out ('move_forward', 'turn_left',
    /// 'turn_right' or 'stop').
    fn act(&mut self, observations: &Bound<'_, PyDict>) -> PyResult<&'static str> {
        let p = parse(observations, self.features.as_ref().map(|_| self.d_f))?;
        let goal = p.goal.ok_or_else(|| {
            PyValueError::new_err("observation has no 'goal' (the goal category as text)")
        })?;
        match &self.goal {
            Some(g) if *g == goal => {}
            Some(g) => {
                return Err(PyValueError::new_err(format!(
                "goal: {goal:?}, but this episode's goal is {g:?} (call reset() between episodes)"
            )))
            }
            None => {
                if let Some(features) = &self.features {
                    let feature = p.goal_feature.ok_or_else(|| {
                        PyValueError::new_err(
                            "observation has no 'goal_feature' (the goal text's feature, [D_f])",
                        )
                    })?;
                    features.give_goal(feature).map_err(value_error)?;
                }
                self.agent.reset(&goal).map_err(value_error)?;
                self.goal = Some(goal);
                (self.steps, self.start) = (0, self.agent.timings());
            }
        }
        if let Some(features) = &self.features {
            features.give_frames(p.features).map_err(value_error)?;
        }
        let action = self.agent.act(&p.obs).map_err(value_error)?;
        self.steps += 1;
        Ok(action_name(action))
    }

    /// The effective settings: `agent`, `backend`, `precision`, `max_range`, `features` and every
    /// AgentConfig field.
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("agent", &self.kind)?;
        d.set_item("backend", &self.backend)?;
        d.set_item("precision", &self.precision)?;
        d.set_item("max_range", short(self.agent.perception.max_range))?;
        d.set_item("features", &self.source)?;
        settings(&d, &self.agent.config)?;
        Ok(d)
    }

    /// Milliseconds per step by part (features_ms, memory_ms, predictor_ms, planner_ms), averaged
    /// over the current episode's steps, and `steps`; all 0 before the first step.
    fn timings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (now, n) = (self.agent.timings(), self.steps.max(1) as f64);
        let d = PyDict::new(py);
        let parts = [
            ("features_ms", now.features_ms - self.start.features_ms),
            ("memory_ms", now.memory_ms - self.start.memory_ms),
            ("predictor_ms", now.predictor_ms - self.start.predictor_ms),
            ("planner_ms", now.planner_ms - self.start.planner_ms),
        ];
        for (name, total) in parts {
            d.set_item(name, if self.steps == 0 { 0.0 } else { total / n })?;
        }
        d.set_item("steps", self.steps)?;
        Ok(d)
    }

    /// The agent after its latest step: `mode`, `subgoal` ([x, y] or None), `verified` (the goal
    /// landmark as a dict, or None) and `frontiers` ([x, y] each).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.agent.state();
        let d = PyDict::new(py);
        // The mode's name is its serde name, as the engine's logs write it.
        let mode = serde_json::to_value(s.mode).map_err(value_error)?;
        d.set_item("mode", mode.as_str().unwrap_or_default())?;
        d.set_item("subgoal", s.subgoal.map(|p| p.to_vec()))?;
        let verified = match &s.verified {
            Some(l) => {
                let v = PyDict::new(py);
                v.set_item("id", l.id)?;
                v.set_item("category", &l.category)?;
                v.set_item("centroid", l.centroid.to_vec())?;
                v.set_item("confidence", l.confidence)?;
                v.set_item("observations", l.observations)?;
                Some(v)
            }
            None => None,
        };
        d.set_item("verified", verified)?;
        let frontiers: Vec<Vec<f32>> = s.frontiers.iter().map(|p| p.to_vec()).collect();
        d.set_item("frontiers", frontiers)?;
        Ok(d)
    }

    /// The agent's memory, saved to `path` (load it with `glam.Memory.load`).
    fn save_memory(&self, path: PathBuf) -> PyResult<()> {
        self.agent.memory.save(&path).map_err(value_error)
    }
}
