//! `glam.Memory`: the spatiotemporal memory, updated from observation dicts (the same
//! perception path as the agent: features fused per voxel, detection masks into landmarks),
//! with map tokens, retrieval, spatial questions, save, load and pictures.

use std::path::PathBuf;

use glam_engine::memory::{questions, Memory as Engine, MemoryConfig, Retrieval};
use glam_engine::nav::Timings;
use glam_engine::perception::Perception;
use glam_engine::robot::{Pose, ProvidedFeatures};
use glam_engine::tokens::{map_tokens, TokenHistory, TokenPolicy};
use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays::{array, f32s, value_error};
use crate::observation::parse;

#[pyclass(module = "glam._glam", unsendable)]
pub struct Memory {
    memory: Engine,
    features: ProvidedFeatures,
    perception: Perception,
}

fn wrap(memory: Engine, max_range: f32) -> Memory {
    let features = ProvidedFeatures::new(memory.voxels.d_f);
    Memory {
        perception: Perception {
            service: Box::new(features.clone()),
            max_range,
            mask_stride: 4,
        },
        features,
        memory,
    }
}

fn answer<'py>(py: Python<'py>, a: questions::Answer) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("text", a.text)?;
    d.set_item("landmarks", a.landmarks)?;
    Ok(d)
}

#[pymethods]
impl Memory {
    /// An empty memory: voxels of `voxel_size` metres with `d_f` features, landmarks fused within
    /// `merge_distance` and dropped after `miss_limit` misses, places every `place_spacing` m.
    /// What is not given is the engine's default (glam_engine::memory::MemoryConfig).
    #[new]
    #[pyo3(signature = (voxel_size = None, d_f = 32, merge_distance = None, miss_limit = None, place_spacing = None, max_range = 10.0))]
    fn new(
        voxel_size: Option<f32>,
        d_f: usize,
        merge_distance: Option<f32>,
        miss_limit: Option<u32>,
        place_spacing: Option<f32>,
        max_range: f32,
    ) -> Self {
        let d = MemoryConfig::default();
        let config = MemoryConfig {
            voxel_size: voxel_size.unwrap_or(d.voxel_size),
            merge_distance: merge_distance.unwrap_or(d.merge_distance),
            miss_limit: miss_limit.unwrap_or(d.miss_limit),
            place_spacing: place_spacing.unwrap_or(d.place_spacing),
        };
        wrap(Engine::new(&config, d_f), max_range)
    }

    /// Fuses one observation dict (the keys of `NavAgent.act`; no goal needed) at update `step`.
    /// Returns the detections as the memory took them: category, confidence, world points.
    fn observe<'py>(
        &mut self,
        py: Python<'py>,
        observation: &Bound<'py, PyDict>,
        step: u64,
    ) -> PyResult<Bound<'py, PyList>> {
        let p = parse(observation, Some(self.memory.voxels.d_f))?;
        self.features.give_frames(p.features).map_err(value_error)?;
        let mut timings = Timings::default();
        let dets = self
            .perception
            .update(&mut self.memory, &p.obs, step, &mut timings)
            .map_err(value_error)?;
        let out = PyList::empty(py);
        for d in dets {
            let x = PyDict::new(py);
            x.set_item("category", d.category)?;
            x.set_item("confidence", d.confidence)?;
            let n = d.points.len();
            x.set_item(
                "points",
                array(py, &[n, 3], d.points.into_iter().flatten().collect())?,
            )?;
            out.append(x)?;
        }
        Ok(out)
    }

    /// Voxels held.
    fn __len__(&self) -> usize {
        self.memory.voxels.len()
    }

    /// The landmarks: id, category, centroid, extent, confidence, observations, first and last
    /// seen, and the mean feature.
    #[getter]
    fn landmarks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for l in &self.memory.landmarks.landmarks {
            let x = PyDict::new(py);
            x.set_item("id", l.id)?;
            x.set_item("category", &l.category)?;
            x.set_item("centroid", l.centroid.to_vec())?;
            x.set_item(
                "extent",
                l.extent.iter().map(|e| e.to_vec()).collect::<Vec<_>>(),
            )?;
            x.set_item("confidence", l.confidence)?;
            x.set_item("observations", l.observations)?;
            x.set_item("first_seen", l.first_seen)?;
            x.set_item("last_seen", l.last_seen)?;
            x.set_item("feature", l.feature.clone().into_pyarray(py))?;
            out.append(x)?;
        }
        Ok(out)
    }

    /// The places of the place graph: position, landmarks seen from it; and its edges.
    #[getter]
    fn places<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let nodes = PyList::empty(py);
        for p in &self.memory.places.places {
            let x = PyDict::new(py);
            x.set_item("position", p.position.to_vec())?;
            x.set_item("landmarks", p.landmarks.clone())?;
            nodes.append(x)?;
        }
        let d = PyDict::new(py);
        d.set_item("places", nodes)?;
        d.set_item("edges", self.memory.places.edges.clone())?;
        Ok(d)
    }

    /// GLaM's map inputs now, for a robot at `pose` (x, y, yaw): the occupied voxels coarsened
    /// into tokens of `token_size` metres (by default the voxel), the N nearest, as one history
    /// step of H
    /// (`map_features [H*N, D_f]`, `map_coords [H*N, 3]`, `map_mask [H*N]`; older steps padded).
    /// The agent keeps a real history; this is one step of it.
    #[pyo3(signature = (pose, h, n, token_size = None))]
    fn map_tokens<'py>(
        &self,
        py: Python<'py>,
        pose: &Bound<'py, PyAny>,
        h: usize,
        n: usize,
        token_size: Option<f32>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let token_size = token_size.unwrap_or(self.memory.voxels.voxel_size);
        let (_, p) = f32s("pose", pose, &[Some(3)])?;
        let robot = Pose {
            x: p[0],
            y: p[1],
            yaw: p[2],
        }
        .robot_to_world();
        let mut history = TokenHistory::new(
            h,
            n,
            token_size,
            self.memory.voxels.d_f,
            TokenPolicy::Nearest,
        );
        history.push(map_tokens(&self.memory.voxels, token_size));
        let inputs = history.assemble(&robot);
        let d = PyDict::new(py);
        d.set_item(
            "map_features",
            array(py, &[h * n, self.memory.voxels.d_f], inputs.features)?,
        )?;
        let coords: Vec<i32> = inputs.coords.into_iter().flatten().collect();
        d.set_item(
            "map_coords",
            coords.into_pyarray(py).reshape(vec![h * n, 3])?,
        )?;
        let mask: Vec<u8> = inputs.mask.into_iter().map(u8::from).collect();
        d.set_item("map_mask", mask.into_pyarray(py))?;
        Ok(d)
    }

    /// Candidate places for a goal of `category` (and its text feature, if known), best first:
    /// position, score, landmarks, voxels, place.
    #[pyo3(signature = (category, goal_feature = None, k = 5))]
    fn candidates<'py>(
        &self,
        py: Python<'py>,
        category: &str,
        goal_feature: Option<&Bound<'py, PyAny>>,
        k: usize,
    ) -> PyResult<Bound<'py, PyList>> {
        let feature = goal_feature
            .map(|g| f32s("goal_feature", g, &[Some(self.memory.voxels.d_f)]).map(|x| x.1))
            .transpose()?;
        let how = Retrieval {
            k,
            ..Retrieval::default()
        };
        let out = PyList::empty(py);
        for c in self.memory.candidates(category, feature.as_deref(), how) {
            let x = PyDict::new(py);
            x.set_item("position", c.position.to_vec())?;
            x.set_item("score", c.score)?;
            x.set_item("landmarks", c.landmarks)?;
            x.set_item(
                "voxels",
                c.voxels.iter().map(|v| v.to_vec()).collect::<Vec<_>>(),
            )?;
            x.set_item("place", c.place)?;
            out.append(x)?;
        }
        Ok(out)
    }

    /// A spatial question in words ("what is next to the bed?", "where is the sofa?") asked from
    /// `position` (x, y, z): {"text", "landmarks": [(id, distance)]}.
    #[pyo3(signature = (question, position = (0.0, 0.0, 0.0)))]
    fn ask<'py>(
        &self,
        py: Python<'py>,
        question: &str,
        position: (f32, f32, f32),
    ) -> PyResult<Bound<'py, PyDict>> {
        let a = questions::ask(
            &self.memory.landmarks,
            question,
            [position.0, position.1, position.2],
        )
        .map_err(pyo3::exceptions::PyValueError::new_err)?;
        answer(py, a)
    }

    /// The `k` landmarks nearest the most confident landmark of `category`.
    #[pyo3(signature = (category, k = 3))]
    fn next_to<'py>(
        &self,
        py: Python<'py>,
        category: &str,
        k: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        answer(py, questions::next_to(&self.memory.landmarks, category, k))
    }

    /// Where `category` was last seen, and how far from `position`.
    fn last_seen<'py>(
        &self,
        py: Python<'py>,
        category: &str,
        position: (f32, f32, f32),
    ) -> PyResult<Bound<'py, PyDict>> {
        answer(
            py,
            questions::last_seen(
                &self.memory.landmarks,
                category,
                [position.0, position.1, position.2],
            ),
        )
    }

    /// Saves the whole memory, exactly.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.memory.save(&path).map_err(value_error)
    }

    /// A memory saved by `save` (or by `glam demo`); a truncated or corrupt file is an error.
    #[staticmethod]
    #[pyo3(signature = (path, max_range = 10.0))]
    fn load(path: PathBuf, max_range: f32) -> PyResult<Self> {
        Ok(wrap(Engine::load(&path).map_err(value_error)?, max_range))
    }

    /// Whether two memories hold exactly the same voxels, landmarks and places.
    fn __eq__(&self, other: &Self) -> bool {
        self.memory == other.memory
    }

    /// A top-down PNG: occupancy (of voxels within `heights`, metres, if given), landmarks
    /// labelled, the place graph.
    #[pyo3(signature = (path, pixels_per_metre = 40.0, heights = None))]
    fn render(
        &self,
        path: PathBuf,
        pixels_per_metre: f32,
        heights: Option<(f32, f32)>,
    ) -> PyResult<()> {
        self.memory
            .render(&path, pixels_per_metre, heights.map(|(a, b)| [a, b]))
            .map_err(value_error)
    }
}
