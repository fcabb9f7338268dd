//! `glam predict` files: a batch of samples (with optional targets) in, predictions and scores
//! out. The tensor names and shapes are listed in the README.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::tensor::{read_tensors, write_tensors, FileTensor, OutTensor, Tensor};

use crate::model::{GlamConfig, ModelError, Prediction, Sample, Scores, Targets};

const NAMES: [&str; 12] = [
    "map_features",
    "map_coords",
    "map_mask",
    "map_cells",
    "goal_ids",
    "goal_mask",
    "pose",
    "query_coords",
    "target_map",
    "target_mask",
    "target_waypoints",
    "waypoint_mask",
];

/// A batch read from an input file.
pub struct GlamBatch {
    pub samples: Vec<Sample>,
    /// Per sample, `[F, Q]` flattened.
    pub query_coords: Vec<Vec<[i32; 3]>>,
    /// Per sample, when the file has targets.
    pub targets: Option<Vec<Targets>>,
    /// Visual queries per horizon step.
    pub queries: usize,
}

struct Reader {
    path: PathBuf,
    tensors: BTreeMap<String, FileTensor>,
}

impl Reader {
    fn err(&self, name: &str, reason: String) -> ModelError {
        ModelError::InputFile {
            path: self.path.clone(),
            name: name.into(),
            reason,
        }
    }

    fn take(&mut self, name: &str, shape: &[usize]) -> Result<Option<FileTensor>, ModelError> {
        match self.tensors.remove(name) {
            Some(t) if t.shape != shape => {
                Err(self.err(name, format!("has shape {:?}, expected {shape:?}", t.shape)))
            }
            other => Ok(other),
        }
    }

    fn need(&mut self, name: &str, shape: &[usize]) -> Result<FileTensor, ModelError> {
        self.take(name, shape)?
            .ok_or_else(|| self.err(name, format!("missing (expected shape {shape:?})")))
    }

    fn mask(&mut self, name: &str, shape: &[usize]) -> Result<Option<Vec<bool>>, ModelError> {
        let Some(t) = self.take(name, shape)? else {
            return Ok(None);
        };
        let v = t.to_i64()?;
        if let Some(x) = v.data.iter().find(|&&x| x != 0 && x != 1) {
            return Err(self.err(name, format!("values must be 0 or 1, found {x}")));
        }
        Ok(Some(v.data.iter().map(|&x| x == 1).collect()))
    }

    /// `[.., 2]` (level, kind) pairs, each a byte.
    fn cells(&mut self, name: &str, shape: &[usize]) -> Result<Option<Vec<[u8; 2]>>, ModelError> {
        let Some(t) = self.take(name, shape)? else {
            return Ok(None);
        };
        let v = t.to_i64()?;
        if let Some(x) = v.data.iter().find(|&&x| u8::try_from(x).is_err()) {
            return Err(self.err(name, format!("values must be 0..=255, found {x}")));
        }
        Ok(Some(
            v.data
                .chunks_exact(2)
                .map(|c| [c[0] as u8, c[1] as u8])
                .collect(),
        ))
    }

    fn coords(&mut self, name: &str, shape: &[usize]) -> Result<Vec<[i32; 3]>, ModelError> {
        let t = self.need(name, shape)?.to_i64()?;
        t.data
            .chunks_exact(3)
            .map(|c| {
                let conv = |v: i64| {
                    i32::try_from(v)
                        .map_err(|_| self.err(name, format!("value {v} does not fit in i32")))
                };
                Ok([conv(c[0])?, conv(c[1])?, conv(c[2])?])
            })
            .collect()
    }
}

impl GlamBatch {
    /// Reads and checks an input file against the model's sizes. `goal` (ids from `--goal`
    /// text) replaces `goal_ids` and `goal_mask` for every sample.
    pub fn from_file(
        path: &Path,
        cfg: &GlamConfig,
        goal: Option<&[i64]>,
    ) -> Result<Self, ModelError> {
        Self::from_tensors(path, read_tensors(path)?, cfg, goal)
    }

    /// [`GlamBatch::from_file`] on tensors already in memory; `source` names them in errors.
    pub fn from_tensors(
        source: &Path,
        tensors: BTreeMap<String, FileTensor>,
        cfg: &GlamConfig,
        goal: Option<&[i64]>,
    ) -> Result<Self, ModelError> {
        let mut r = Reader {
            path: source.to_path_buf(),
            tensors,
        };
        if let Some(name) = r.tensors.keys().find(|n| !NAMES.contains(&n.as_str())) {
            return Err(r.err(
                name,
                format!("unexpected tensor (expected {})", NAMES.join(", ")),
            ));
        }
        let pose = r.tensors.get("pose").map(|t| t.shape.clone());
        let b = match pose.as_deref() {
            Some([b, 4]) if *b > 0 => *b,
            Some(s) => {
                return Err(r.err(
                    "pose",
                    format!("has shape {s:?}, expected [B, 4] with B >= 1"),
                ))
            }
            None => return Err(r.err("pose", "missing (expected shape [B, 4])".into())),
        };
        let q = match r
            .tensors
            .get("query_coords")
            .map(|t| t.shape.clone())
            .as_deref()
        {
            Some(&[qb, f, q, 3]) if qb == b && f == cfg.f && q > 0 => q,
            Some(s) => {
                return Err(r.err(
                    "query_coords",
                    format!(
                        "has shape {s:?}, expected [{b}, {}, Q, 3] with Q >= 1",
                        cfg.f
                    ),
                ))
            }
            None => {
                return Err(r.err(
                    "query_coords",
                    format!("missing (expected shape [{b}, {}, Q, 3])", cfg.f),
                ))
            }
        };
        let (slots, f, d) = (cfg.h * cfg.n, cfg.f, cfg.d_f);
        let features = r.need("map_features", &[b, slots, d])?.to_f32()?;
        let coords = r.coords("map_coords", &[b, slots, 3])?;
        let map_mask = r.mask("map_mask", &[b, slots])?.ok_or_else(|| {
            r.err(
                "map_mask",
                format!("missing (expected shape [{b}, {slots}])"),
            )
        })?;
        let cells = match (r.cells("map_cells", &[b, slots, 2])?, cfg.levels) {
            (None, Some(_)) => {
                return Err(r.err(
                    "map_cells",
                    format!(
                        "missing (expected shape [{b}, {slots}, 2]: a token_order_version 2 model)"
                    ),
                ))
            }
            (Some(_), None) => {
                return Err(r.err(
                    "map_cells",
                    "given to a token_order_version 1 model, whose tokens have no cells".into(),
                ))
            }
            (cells, _) => cells.unwrap_or_default(),
        };
        let pose = r.need("pose", &[b, 4])?.to_f32()?;
        let queries = r.coords("query_coords", &[b, f, q, 3])?;
        let (goal_ids, goal_mask, g) = match goal {
            Some(ids) => {
                r.tensors.remove("goal_ids");
                r.tensors.remove("goal_mask");
                (ids.repeat(b), vec![true; ids.len() * b], ids.len())
            }
            None => {
                let g = match r.tensors.get("goal_ids").map(|t| t.shape.clone()).as_deref() {
                    Some(&[gb, g]) if gb == b => g,
                    Some(s) => return Err(r.err("goal_ids", format!("has shape {s:?}, expected [{b}, G]"))),
                    None => return Err(r.err("goal_ids", format!("missing (expected shape [{b}, G]); or give the goal as text with --goal"))),
                };
                let ids = r.need("goal_ids", &[b, g])?.to_i64()?.data;
                let mask = r
                    .mask("goal_mask", &[b, g])?
                    .unwrap_or_else(|| vec![true; b * g]);
                (ids, mask, g)
            }
        };
        let target_map = r
            .take("target_map", &[b, f, q, d])?
            .map(|t| t.to_f32())
            .transpose()?;
        let target_mask = r.mask("target_mask", &[b, f, q])?;
        let target_wp = r
            .take("target_waypoints", &[b, f, 3])?
            .map(|t| t.to_f32())
            .transpose()?;
        let waypoint_mask = r.mask("waypoint_mask", &[b, f])?;
        if target_mask.is_some() && target_map.is_none() {
            return Err(r.err("target_mask", "given without target_map".into()));
        }
        if waypoint_mask.is_some() && target_wp.is_none() {
            return Err(r.err("waypoint_mask", "given without target_waypoints".into()));
        }
        let has_targets = target_map.is_some() || target_wp.is_some();
        for (name, t) in [
            ("map_features", Some(&features)),
            ("pose", Some(&pose)),
            ("target_map", target_map.as_ref()),
            ("target_waypoints", target_wp.as_ref()),
        ] {
            if let Some(i) = t.and_then(|t| t.data.iter().position(|v| !v.is_finite())) {
                return Err(r.err(name, format!("non-finite value at flat index {i}")));
            }
        }
        let mut samples = Vec::with_capacity(b);
        let mut query_coords = Vec::with_capacity(b);
        let mut targets = Vec::with_capacity(b);
        for s in 0..b {
            let p = &pose.data[s * 4..(s + 1) * 4];
            samples.push(Sample {
                map_features: features.data[s * slots * d..(s + 1) * slots * d].to_vec(),
                map_coords: coords[s * slots..(s + 1) * slots].to_vec(),
                map_mask: map_mask[s * slots..(s + 1) * slots].to_vec(),
                map_cells: cells
                    .get(s * slots..(s + 1) * slots)
                    .unwrap_or_default()
                    .to_vec(),
                goal_ids: goal_ids[s * g..(s + 1) * g].to_vec(),
                goal_mask: goal_mask[s * g..(s + 1) * g].to_vec(),
                pose: [p[0], p[1], p[2], p[3]],
            });
            query_coords.push(queries[s * f * q..(s + 1) * f * q].to_vec());
            targets.push(Targets {
                target_map: target_map.as_ref().map_or_else(
                    || vec![0.0; f * q * d],
                    |t| t.data[s * f * q * d..(s + 1) * f * q * d].to_vec(),
                ),
                target_mask: match (&target_map, &target_mask) {
                    (None, _) => vec![false; f * q],
                    (Some(_), None) => vec![true; f * q],
                    (Some(_), Some(m)) => m[s * f * q..(s + 1) * f * q].to_vec(),
                },
                target_waypoints: target_wp.as_ref().map_or_else(
                    || vec![[0.0; 3]; f],
                    |t| {
                        t.data[s * f * 3..(s + 1) * f * 3]
                            .chunks_exact(3)
                            .map(|w| [w[0], w[1], w[2]])
                            .collect()
                    },
                ),
                waypoint_mask: match (&target_wp, &waypoint_mask) {
                    (None, _) => vec![false; f],
                    (Some(_), None) => vec![true; f],
                    (Some(_), Some(m)) => m[s * f..(s + 1) * f].to_vec(),
                },
            });
        }
        Ok(Self {
            samples,
            query_coords,
            targets: has_targets.then_some(targets),
            queries: q,
        })
    }
}

/// Predictions (and scores) of a batch, stacked for writing.
pub struct GlamOutput {
    pub future_map: Tensor,
    pub waypoint_latents: Tensor,
    pub waypoints: Tensor,
    pub scores: Option<Vec<Scores>>,
}

impl GlamBatch {
    /// Writes the batch in the layout [`GlamBatch::from_file`] reads (goal ids padded to the
    /// longest goal, with `goal_mask`; targets when the batch has them).
    pub fn write(&self, path: &Path) -> Result<(), ModelError> {
        let b = self.samples.len();
        let (slots, d) = self.samples.first().map_or((0, 0), |s| {
            (
                s.map_mask.len(),
                s.map_features.len() / s.map_mask.len().max(1),
            )
        });
        let g = self
            .samples
            .iter()
            .map(|s| s.goal_ids.len())
            .max()
            .unwrap_or(0);
        let fq = self.query_coords.first().map_or(0, Vec::len);
        let f = fq / self.queries.max(1);
        let flags = |v: &mut dyn Iterator<Item = bool>| v.map(u8::from).collect::<Vec<u8>>();
        let features = Tensor::new(
            &[b, slots, d],
            self.samples
                .iter()
                .flat_map(|s| s.map_features.iter().copied())
                .collect(),
        );
        let coords: Vec<i32> = self
            .samples
            .iter()
            .flat_map(|s| s.map_coords.iter().flatten().copied())
            .collect();
        let mask = flags(&mut self.samples.iter().flat_map(|s| s.map_mask.iter().copied()));
        let cells: Vec<u8> = self
            .samples
            .iter()
            .flat_map(|s| s.map_cells.iter().flatten().copied())
            .collect();
        let mut ids = vec![0i64; b * g];
        let mut gmask = vec![0u8; b * g];
        for (i, s) in self.samples.iter().enumerate() {
            for (j, (&id, &m)) in s.goal_ids.iter().zip(&s.goal_mask).enumerate() {
                ids[i * g + j] = id;
                gmask[i * g + j] = u8::from(m);
            }
        }
        let pose = Tensor::new(&[b, 4], self.samples.iter().flat_map(|s| s.pose).collect());
        let queries: Vec<i32> = self
            .query_coords
            .iter()
            .flatten()
            .flatten()
            .copied()
            .collect();
        let q = self.queries;
        let mut out: Vec<(String, OutTensor)> = vec![
            ("map_features".into(), OutTensor::F32(&features)),
            (
                "map_coords".into(),
                OutTensor::I32(vec![b, slots, 3], &coords),
            ),
            ("map_mask".into(), OutTensor::U8(vec![b, slots], &mask)),
            ("goal_ids".into(), OutTensor::I64(vec![b, g], &ids)),
            ("goal_mask".into(), OutTensor::U8(vec![b, g], &gmask)),
            ("pose".into(), OutTensor::F32(&pose)),
            (
                "query_coords".into(),
                OutTensor::I32(vec![b, f, q, 3], &queries),
            ),
        ];
        // Only a version-2 batch has cells, every sample of it.
        if !cells.is_empty() {
            out.push(("map_cells".into(), OutTensor::U8(vec![b, slots, 2], &cells)));
        }
        let t = self.targets.as_deref().unwrap_or(&[]);
        let target_map = Tensor::new(
            &[b, f, q, d],
            t.iter()
                .flat_map(|t| t.target_map.iter().copied())
                .collect(),
        );
        let target_mask = flags(&mut t.iter().flat_map(|t| t.target_mask.iter().copied()));
        let wps = Tensor::new(
            &[b, f, 3],
            t.iter()
                .flat_map(|t| t.target_waypoints.iter().flatten().copied())
                .collect(),
        );
        let wp_mask = flags(&mut t.iter().flat_map(|t| t.waypoint_mask.iter().copied()));
        if self.targets.is_some() {
            out.push(("target_map".into(), OutTensor::F32(&target_map)));
            out.push((
                "target_mask".into(),
                OutTensor::U8(vec![b, f, q], &target_mask),
            ));
            out.push(("target_waypoints".into(), OutTensor::F32(&wps)));
            out.push(("waypoint_mask".into(), OutTensor::U8(vec![b, f], &wp_mask)));
        }
        write_tensors(path, &out).map_err(ModelError::from)
    }
}

impl GlamOutput {
    pub fn new(cfg: &GlamConfig, predictions: &[Prediction], scores: Option<Vec<Scores>>) -> Self {
        let b = predictions.len();
        let q = predictions.first().map_or(0, |p| p.queries);
        let stack = |shape: &[usize], f: &dyn Fn(&Prediction) -> &Vec<f32>| {
            Tensor::new(
                shape,
                predictions
                    .iter()
                    .flat_map(|p| f(p).iter().copied())
                    .collect(),
            )
        };
        Self {
            future_map: stack(&[b, cfg.f, q, cfg.d_f], &|p| &p.future_map),
            waypoint_latents: stack(&[b, cfg.f, cfg.d_w], &|p| &p.waypoint_latents),
            waypoints: stack(&[b, cfg.f, 3], &|p| &p.waypoints),
            scores,
        }
    }

    /// Writes `future_map`, `waypoint_latents`, `waypoints` and, with scores, `loss_map`,
    /// `loss_waypoint`, `loss`, `translation_error_m`, `heading_error_deg` (NaN where undefined)
    /// and the flags `has_map_target`, `has_waypoint_target`.
    pub fn write(&self, path: &Path) -> Result<(), ModelError> {
        let columns = self.score_columns();
        Ok(crate::tensor::write_tensors(path, &self.tensors(&columns))?)
    }

    /// The score columns and flags, when there are scores (for [`GlamOutput::tensors`]).
    pub fn score_columns(&self) -> Columns {
        match &self.scores {
            Some(s) => score_columns(s),
            None => (vec![], vec![]),
        }
    }

    /// Every output tensor by name, as [`GlamOutput::write`] writes them.
    pub fn tensors<'a>(&'a self, columns: &'a Columns) -> Vec<(String, OutTensor<'a>)> {
        let mut out: Vec<(String, OutTensor)> = vec![
            ("future_map".into(), OutTensor::F32(&self.future_map)),
            (
                "waypoint_latents".into(),
                OutTensor::F32(&self.waypoint_latents),
            ),
            ("waypoints".into(), OutTensor::F32(&self.waypoints)),
        ];
        let (columns, flags) = columns;
        let b = self.waypoints.shape[0];
        out.extend(
            columns
                .iter()
                .map(|(n, t)| (n.to_string(), OutTensor::F32(t))),
        );
        out.extend(
            flags
                .iter()
                .map(|(n, v)| (n.to_string(), OutTensor::U8(vec![b], v))),
        );
        out
    }
}

/// Score columns (f32, NaN where undefined) and flags (u8), by name.
pub type Columns = (Vec<(&'static str, Tensor)>, Vec<(&'static str, Vec<u8>)>);

fn score_columns(scores: &[Scores]) -> Columns {
    let b = scores.len();
    let col = |f: fn(&Scores) -> Option<f32>| {
        Tensor::new(
            &[b],
            scores.iter().map(|s| f(s).unwrap_or(f32::NAN)).collect(),
        )
    };
    let columns = vec![
        ("loss_map", col(|s| s.loss_map)),
        ("loss_waypoint", col(|s| s.loss_waypoint)),
        ("loss", col(|s| s.loss)),
        ("translation_error_m", col(|s| s.translation_error_m)),
        ("heading_error_deg", col(|s| s.heading_error_deg)),
    ];
    let flags = vec![
        (
            "has_map_target",
            scores
                .iter()
                .map(|s| u8::from(s.loss_map.is_some()))
                .collect(),
        ),
        (
            "has_waypoint_target",
            scores
                .iter()
                .map(|s| u8::from(s.loss_waypoint.is_some()))
                .collect(),
        ),
    ];
    (columns, flags)
}
