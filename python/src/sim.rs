//! `glam.Sim`: the built-in simulator, on the same episodes as `glam eval`, with observations as
//! dicts (features from the simulator's synthetic feature service, as `glam eval` computes them).

use std::path::PathBuf;

use glam_engine::robot::{Environment, FeatureService, Observation};
use glam_engine::sim::{
    generate, Episode, EpisodeSet, Homes, Scene, SimConfig, Simulator, Split, SyntheticFeatures,
    ROOM_SURFACES, VIEW_NAMES,
};
use pyo3::exceptions::{PyIndexError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::value_error;
use crate::observation::{parse_action, to_dict};

#[pyclass(module = "glam._glam", unsendable)]
pub struct Sim {
    sim: Simulator,
    episodes: Vec<Episode>,
    d_f: usize,
    service: Option<SyntheticFeatures>,
    goal: Option<(String, Vec<f32>)>,
    done: bool,
}

/// A JSON value as the Python object `json.loads` makes of it.
pub fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),))
}

impl Sim {
    fn observe<'py>(&mut self, py: Python<'py>, obs: &Observation) -> PyResult<Bound<'py, PyDict>> {
        let (Some(service), Some((goal, feature))) = (self.service.as_mut(), &self.goal) else {
            return Err(PyRuntimeError::new_err("Sim: call reset(i) first"));
        };
        let features = obs
            .frames
            .iter()
            .map(|f| service.frame_features(f))
            .collect::<Result<Vec<_>, _>>()
            .map_err(value_error)?;
        self.done = obs.done;
        to_dict(py, obs, &features, goal, feature)
    }
}

/// Instance ids below the first object's (`FIRST_OBJECT` = 16 in glam_engine::sim's scene, not
/// exported) are the shared surfaces: floor, ceiling, wall.
const SURFACE_IDS: std::ops::Range<u32> = 1..16;

/// Every instance id the scene's images can hold, with its class: the shared surfaces, each
/// room's own floor and walls (hard homes), the objects.
fn id_classes(scene: &Scene) -> Vec<(u32, &'static str)> {
    let rooms = if scene.homes.is_easy() {
        0
    } else {
        scene.rooms.len() as u32
    };
    SURFACE_IDS
        .chain(ROOM_SURFACES..ROOM_SURFACES + 2 * rooms)
        .chain(scene.objects.iter().map(|o| o.id))
        .map(|id| (id, scene.class_of(id)))
        .filter(|(_, c)| *c != "nothing")
        .collect()
}

#[pymethods]
impl Sim {
    /// Episodes from a `glam sim episodes` file, or `count` episodes of `split` from `seed`
    /// (the episodes `glam eval --split S --count N --seed K` runs). `d_f`: feature width.
    #[new]
    #[pyo3(signature = (episodes = None, split = "val", count = 4, seed = 0, d_f = 32, homes = "easy"))]
    fn new(
        episodes: Option<PathBuf>,
        split: &str,
        count: usize,
        seed: u64,
        d_f: usize,
        homes: &str,
    ) -> PyResult<Self> {
        let config = SimConfig::default();
        let episodes = match episodes {
            Some(path) => EpisodeSet::load(&path).map_err(value_error)?.episodes,
            None => {
                let split = match split {
                    "train" => Split::Train,
                    "val" => Split::Val,
                    "test" => Split::Test,
                    other => {
                        return Err(PyValueError::new_err(format!(
                            "split {other:?}: expected 'train', 'val' or 'test'"
                        )))
                    }
                };
                let homes = match homes {
                    "easy" => Homes::Easy,
                    "hard" => Homes::Hard,
                    other => {
                        return Err(PyValueError::new_err(format!(
                            "homes {other:?}: expected 'easy' or 'hard'"
                        )))
                    }
                };
                generate(split, homes, count, seed, config.rig.camera_height)
            }
        };
        Ok(Self {
            sim: Simulator::new(config),
            episodes,
            d_f,
            service: None,
            goal: None,
            done: true,
        })
    }

    fn __len__(&self) -> usize {
        self.episodes.len()
    }

    /// Episode `i` as a dict (id, split, scene_seed, start, goal, goal_instances,
    /// geodesic_distance).
    fn episode<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyAny>> {
        let ep = self.episodes.get(i).ok_or_else(|| {
            PyIndexError::new_err(format!("episode {i}: there are {}", self.episodes.len()))
        })?;
        json_to_py(py, &serde_json::to_value(ep).map_err(value_error)?)
    }

    /// Starts episode `i`; returns the first observation.
    fn reset<'py>(&mut self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        let ep = self
            .episodes
            .get(i)
            .ok_or_else(|| {
                PyIndexError::new_err(format!("episode {i}: there are {}", self.episodes.len()))
            })?
            .clone();
        let obs = self.sim.reset(&ep).map_err(value_error)?;
        let mut service = SyntheticFeatures::new(self.d_f, 1);
        if let Some(scene) = self.sim.scene() {
            service.set_scene(scene);
        }
        let feature = service.text_feature(&ep.goal).map_err(value_error)?;
        self.service = Some(service);
        self.goal = Some((ep.goal.clone(), feature));
        self.observe(py, &obs)
    }

    /// Takes `action` ('move_forward', 'turn_left', 'turn_right', 'stop').
    fn step<'py>(&mut self, py: Python<'py>, action: &str) -> PyResult<Bound<'py, PyDict>> {
        if self.done {
            return Err(PyRuntimeError::new_err(
                "Sim: the episode is over; call reset(i)",
            ));
        }
        let obs = self.sim.step(parse_action(action)?).map_err(value_error)?;
        self.observe(py, &obs)
    }

    /// The current scene's category table: instance id (as in `instances`) -> category name
    /// (an object's category, or 'floor', 'ceiling', 'wall', and in hard homes the rooms' own
    /// surfaces such as 'kitchen floor').
    fn categories<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let scene = self
            .sim
            .scene()
            .ok_or_else(|| PyRuntimeError::new_err("Sim: call reset(i) first"))?;
        let d = PyDict::new(py);
        for (id, class) in id_classes(scene) {
            d.set_item(id, class)?;
        }
        Ok(d)
    }

    /// The cameras: width, height (pixels), hfov (degrees), camera_height, max_depth (metres)
    /// and views (how many cameras, in the order front, left, back, right).
    fn rig<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut rig = serde_json::to_value(self.sim.config.rig).map_err(value_error)?;
        rig["views"] = VIEW_NAMES.len().into();
        json_to_py(py, &rig)
    }

    /// The width of the features (D_f).
    #[getter]
    fn d_f(&self) -> usize {
        self.d_f
    }

    /// An episode's budget of steps: it ends (a timeout) after this many without a STOP.
    #[getter]
    fn max_steps(&self) -> u32 {
        self.sim.config.max_steps
    }

    /// The episode's metrics so far, computed by the simulator (as in `episodes.jsonl`).
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(
            py,
            &serde_json::to_value(self.sim.metrics()).map_err(value_error)?,
        )
    }
}
