//! GLaM (paper eq. 1): goal, pose and map tokens form a context, run once through the backbone;
//! visual and waypoint queries then read it, each alone, and two heads map them to future map
//! features and waypoint latents. The exact token order, positions and reading rules are in
//! docs/glam-model.md.

use std::path::Path;
use std::sync::Arc;

use crate::backend::cpu::Precision;
use crate::backend::gpu::Gpu;
use crate::backend::{Backend, Cpu};
use crate::tensor::Checkpoint;

mod config;
mod heads;
mod inputs;
mod io;
mod loss;
mod tokenizer;
mod waypoint;

pub use config::GlamConfig;
pub use io::{GlamBatch, GlamOutput};
pub use loss::{masked_mse, Scores, Targets};
pub use tokenizer::GoalTokenizer;
pub use waypoint::WaypointCoder;

use super::linear::Linear;
use super::{Backbone, ContextCache, Family, ModelError, Weights};
use crate::tokens::select_tokens;
use heads::{HeadOutputs, Heads};
use inputs::{ContextInputs, MapInput};
use loss::waypoint_errors;

/// One prediction sample (docs/design.md section 2), as the library takes it.
#[derive(Clone, Debug)]
pub struct Sample {
    /// `[H*N, D_f]`: slot `h*N + i` is token i of history step h (h = 0 the oldest).
    pub map_features: Vec<f32>,
    /// `[H*N]` voxel indices in the current robot frame.
    pub map_coords: Vec<[i32; 3]>,
    /// `[H*N]`, true = valid slot.
    pub map_mask: Vec<bool>,
    /// `[H*N]` (level, kind) of each slot's cell, for a version-2 model; empty for version 1.
    pub map_cells: Vec<[u8; 2]>,
    /// `[G]` goal token ids.
    pub goal_ids: Vec<i64>,
    /// `[G]`, true = valid goal token.
    pub goal_mask: Vec<bool>,
    /// x, y (metres), sin(yaw), cos(yaw).
    pub pose: [f32; 4],
}

/// What GLaM predicts for one sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    /// Queries per horizon step.
    pub queries: usize,
    /// `[F, Q, D_f]`.
    pub future_map: Vec<f32>,
    /// `[F, D_w]`.
    pub waypoint_latents: Vec<f32>,
    /// `[F, 3]` decoded `(dx, dy, dθ)`.
    pub waypoints: Vec<f32>,
}

/// The model's parts on a GPU, the same weights as the CPU's.
struct OnGpu {
    backbone: Backbone<Gpu>,
    input: MapInput<Gpu>,
    heads: Heads<Gpu>,
}

enum Cache {
    Cpu(ContextCache),
    Gpu(ContextCache<Gpu>),
}

/// A sample's processed context: queries read it without changing it.
pub struct GlamContext {
    cache: Cache,
    /// The first text position after the pose token.
    p0: i64,
    /// A context on a GPU that may fail keeps its inputs, so that a read can make it again on
    /// the CPU.
    replay: Option<ContextInputs>,
}

impl GlamContext {
    /// Tokens in the context (goal, pose and valid map tokens).
    pub fn len(&self) -> usize {
        match &self.cache {
            Cache::Cpu(c) => c.len,
            Cache::Gpu(c) => c.len,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The most visual queries per horizon step that one backbone pass of [`Glam::read`] takes.
pub const READ_QUERIES: usize = 256;

/// The GLaM predictor on a CPU backbone.
///
/// Load a model directory once; then, per sample, process its context once and read as many
/// queries from it as needed:
///
/// ```
/// use glam_engine::model::{Glam, GlamBatch};
/// # fn main() -> Result<(), glam_engine::model::ModelError> {
/// let glam = Glam::load("models/glam-tiny".as_ref())?;
/// let batch = GlamBatch::from_file("models/glam-tiny/example.in.safetensors".as_ref(), &glam.config, None)?;
/// let sample = &batch.samples[0];
/// let ctx = glam.context(sample)?;                       // one backbone pass
/// let p = glam.read(&ctx, &batch.query_coords[0])?;        // F * Q visual queries + F waypoints
/// let more = glam.read(&ctx, &[[1, 0, 0]; 4])?;            // later: one more coord per step
/// assert_eq!((p.waypoints.len(), more.queries), (4 * 3, 1));
/// let scores = glam.score(&p, &batch.targets.as_ref().unwrap()[0])?;
/// assert!(scores.loss.is_some());
/// # Ok(()) }
/// ```
pub struct Glam {
    pub config: GlamConfig,
    pub backbone: Arc<Backbone>,
    heads: Heads,
    input: MapInput,
    /// The same backbone, map input and heads on a GPU, when [`Glam::use_gpu`] was called.
    gpu: Option<OnGpu>,
    /// Whether a failure of the GPU sends this and every later call to the CPU.
    fallback: bool,
    /// The GPU's failure that did so.
    gpu_failure: std::sync::Mutex<Option<String>>,
    pose_in: Linear,
    /// `[F, hidden]`.
    query_v: Vec<f32>,
    /// `[F, hidden]`.
    query_w: Vec<f32>,
    tokenizer: Option<GoalTokenizer>,
}

impl Glam {
    /// Loads a model directory: `config.json` and the backbone checkpoint, `glam.json`,
    /// `glam.safetensors`, and `tokenizer.json` when present.
    pub fn load(dir: &Path) -> Result<Self, ModelError> {
        let mut backbone = Backbone::load(dir)?;
        let glam_json = dir.join("glam.json");
        let config = GlamConfig::from_file(&glam_json)?;
        match (config.mrope_section, backbone.config.family) {
            (Some(s), _) => {
                let s = super::qwen::check_sections(s, backbone.config.rotary_dim()).map_err(
                    |reason| ModelError::Config {
                        path: glam_json.clone(),
                        field: "mrope_section".into(),
                        reason,
                    },
                )?;
                backbone.set_mrope_section(s)
            }
            (None, Family::Qwen3) => return Err(ModelError::Config {
                path: glam_json,
                field: "mrope_section".into(),
                reason:
                    "missing: a qwen3 backbone needs the three RoPE sections of the voxel positions"
                        .into(),
            }),
            (None, Family::Qwen3_5) => {}
        }
        let ckpt = Checkpoint::open_file(&dir.join("glam.safetensors"))?;
        ckpt.check_finite()?;
        let w = Weights::new(&ckpt).pp("glam");
        let (hidden, c) = (backbone.config.hidden_size, &config);
        let tokenizer_path = dir.join("tokenizer.json");
        let tokenizer = tokenizer_path
            .exists()
            .then(|| GoalTokenizer::from_file(&tokenizer_path))
            .transpose()?;
        Ok(Self {
            input: MapInput::new(c, hidden, &w)?,
            pose_in: Linear::new(&w.pp("pose_in"), hidden, 4, true)?,
            query_v: w.get_f32("query_v", &[c.f, hidden])?,
            query_w: w.get_f32("query_w", &[c.f, hidden])?,
            heads: Heads::new(c, hidden, &w)?,
            tokenizer,
            config,
            backbone: Arc::new(backbone),
            gpu: None,
            fallback: false,
            gpu_failure: Default::default(),
        })
    }

    /// Computes on the CPU at `precision` from now on: the linear layers of the backbone, the
    /// map input, the heads and the pose input (their weights packed once, here). A GPU in use
    /// keeps its own weights.
    pub fn set_precision(&mut self, precision: Precision) {
        let cpu = Cpu::new(precision);
        self.backbone = Arc::new(self.backbone.at_precision(precision));
        self.input = self.input.on(&cpu);
        self.heads = self.heads.on(&cpu);
        self.pose_in = self.pose_in.on(&cpu);
    }

    /// The precision of the CPU path.
    pub fn precision(&self) -> Precision {
        self.backbone.backend().precision()
    }

    /// Runs on `gpu` from now on: the backbone, the heads and the waypoint coder (weights
    /// uploaded once).
    pub fn use_gpu(&mut self, gpu: Arc<Gpu>) {
        self.gpu = Some(OnGpu {
            input: self.input.on(&*gpu),
            heads: self.heads.on(&*gpu),
            backbone: self.backbone.on(gpu),
        });
    }

    /// The device the model runs on, if it was given one.
    pub fn gpu(&self) -> Option<&Gpu> {
        self.gpu.as_ref().map(|g| g.backbone.backend())
    }

    /// From now on a failure of the GPU (a lost device, memory run out, a refused dispatch) is
    /// recorded ([`Glam::gpu_failure`]) and the call, and every later one, computed on the CPU,
    /// instead of an error. Results are the CPU's then, never a partial GPU result.
    pub fn fall_back_to_cpu(&mut self) {
        self.fallback = true;
    }

    /// Why the GPU was given up, if it was.
    pub fn gpu_failure(&self) -> Option<String> {
        self.gpu_failure
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }

    /// The GPU, unless it has failed.
    fn usable_gpu(&self) -> Option<&OnGpu> {
        self.gpu.as_ref().filter(|_| {
            self.gpu_failure
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .is_none()
        })
    }

    /// `on_gpu` where the GPU is usable, else `on_cpu`; with the fall-back on, a GPU failure is
    /// recorded and `on_cpu` answers.
    fn either<T>(
        &self,
        on_gpu: impl FnOnce(&OnGpu) -> Result<T, ModelError>,
        on_cpu: impl FnOnce() -> Result<T, ModelError>,
    ) -> Result<T, ModelError> {
        let Some(g) = self.usable_gpu() else {
            return on_cpu();
        };
        match on_gpu(g) {
            Err(ModelError::Gpu(e)) if self.fallback => {
                eprintln!("warning: the GPU failed ({e}); computing on the CPU from now on");
                let mut failure = self.gpu_failure.lock().unwrap_or_else(|p| p.into_inner());
                failure.get_or_insert(e.to_string());
                drop(failure);
                on_cpu()
            }
            r => r,
        }
    }

    /// Goal text to token ids with the model's `tokenizer.json`.
    pub fn tokenize(&self, text: &str) -> Result<Vec<i64>, ModelError> {
        match &self.tokenizer {
            Some(t) => t.encode(text),
            None => Err(ModelError::input(
                "goal",
                "this model directory has no tokenizer.json",
            )),
        }
    }

    fn check_coords(&self, name: &str, coords: &[[i32; 3]]) -> Result<(), ModelError> {
        let max = self.config.max_abs_coord;
        // `unsigned_abs`: i32::MIN has no i32 absolute value (`abs` wraps to itself in release).
        match coords
            .iter()
            .position(|c| c.iter().any(|v| v.unsigned_abs() > max.unsigned_abs()))
        {
            Some(i) => Err(ModelError::input(
                name,
                format!(
                    "coordinate {:?} at index {i} is outside -{max}..={max} (max_abs_coord)",
                    coords[i]
                ),
            )),
            None => Ok(()),
        }
    }

    fn validate(&self, s: &Sample) -> Result<(), ModelError> {
        let c = &self.config;
        let slots = c.h * c.n;
        let shape = |name: &str, found: usize, want: usize, what: &str| {
            if found == want {
                Ok(())
            } else {
                Err(ModelError::input(
                    name,
                    format!("has {found} {what}, expected {want}"),
                ))
            }
        };
        shape(
            "map_features",
            s.map_features.len(),
            slots * c.d_f,
            "values (H*N*D_f)",
        )?;
        shape("map_coords", s.map_coords.len(), slots, "slots (H*N)")?;
        shape("map_mask", s.map_mask.len(), slots, "slots (H*N)")?;
        match c.levels {
            None if !s.map_cells.is_empty() => {
                return Err(ModelError::input(
                    "map_cells",
                    "given to a token_order_version 1 model, whose tokens have no cells",
                ))
            }
            None => {}
            Some(_) => shape("map_cells", s.map_cells.len(), slots, "slots (H*N)")?,
        }
        shape(
            "goal_mask",
            s.goal_mask.len(),
            s.goal_ids.len(),
            "entries (one per goal id)",
        )?;
        // Padded slots are inert: only valid slots are checked.
        let valid: Vec<usize> = (0..slots).filter(|&i| s.map_mask[i]).collect();
        if let Some(&i) = valid.iter().find(|&&i| {
            s.map_features[i * c.d_f..(i + 1) * c.d_f]
                .iter()
                .any(|v| !v.is_finite())
        }) {
            let v = s.map_features[i * c.d_f..(i + 1) * c.d_f]
                .iter()
                .find(|v| !v.is_finite())
                .copied()
                .unwrap_or(f32::NAN);
            return Err(ModelError::input(
                "map_features",
                format!("non-finite value {v} in valid slot {i}"),
            ));
        }
        if let Some(v) = s.pose.iter().find(|v| !v.is_finite()) {
            return Err(ModelError::input("pose", format!("non-finite value {v}")));
        }
        let vocab = self.backbone.config.vocab_size as i64;
        if let Some((i, id)) = s
            .goal_ids
            .iter()
            .enumerate()
            .find(|(i, &id)| s.goal_mask[*i] && !(0..vocab).contains(&id))
        {
            return Err(ModelError::input(
                "goal_ids",
                format!("id {id} at index {i} is outside the vocabulary 0..{vocab}"),
            ));
        }
        self.check_coords(
            "map_coords",
            &valid.iter().map(|&i| s.map_coords[i]).collect::<Vec<_>>(),
        )?;
        if let Some(levels) = c.levels {
            if let Some(&i) = valid.iter().find(|&&i| {
                let [level, kind] = s.map_cells[i];
                level > levels || usize::from(kind) >= config::TOKEN_KINDS
            }) {
                return Err(ModelError::input(
                    "map_cells",
                    format!(
                        "slot {i} has (level, kind) {:?}, expected level 0..={levels} and kind 0..{}",
                        s.map_cells[i],
                        config::TOKEN_KINDS
                    ),
                ));
            }
        }
        let goal = s.goal_mask.iter().filter(|&&m| m).count();
        let context = goal + 1 + valid.len();
        if let Some(max) = self
            .backbone
            .config
            .max_position_embeddings
            .filter(|&m| context > m)
        {
            return Err(ModelError::input(
                "goal_ids",
                format!(
                    "a context of {context} tokens ({goal} goal, 1 pose, {} map), more than the model's max_position_embeddings {max}",
                    valid.len()
                ),
            ));
        }
        if valid.is_empty() && goal == 0 {
            return Err(ModelError::input(
                "map_mask",
                "empty context: no valid map token and no valid goal token",
            ));
        }
        Ok(())
    }

    /// Runs a sample's context (goal, pose, valid map tokens) once through the backbone.
    /// Cost: one backbone forward over the context.
    pub fn context(&self, s: &Sample) -> Result<GlamContext, ModelError> {
        self.validate(s)?;
        let c = &self.config;
        // 1. Goal tokens at (p, p, p), padded ones dropped.
        let goal: Vec<usize> = s
            .goal_ids
            .iter()
            .zip(&s.goal_mask)
            .filter(|(_, &m)| m)
            .map(|(&id, _)| id as usize)
            .collect();
        let g = goal.len() as i64;
        let p0 = g + 1;
        let mut head = self.backbone.embed(&goal);
        let mut pos: [Vec<i64>; 3] = std::array::from_fn(|_| (0..g).collect());
        // 2. The pose token at (G, G, G).
        head.extend(
            self.pose_in
                .forward(self.backbone.backend(), &s.pose.to_vec(), 1),
        );
        pos.iter_mut().for_each(|r| r.push(g));
        // 3. Map tokens per history step, nearest first, at P0 + voxel index; `map_in` and the
        // step embedding make them on the backend that runs the context.
        let mut steps = Vec::with_capacity(c.h);
        for h in 0..c.h {
            let step = h * c.n..(h + 1) * c.n;
            let order = select_tokens(&s.map_coords[step.clone()], &s.map_mask[step.clone()], None);
            // Version 2: the feature, then the one-hot level and kind of the token's cell.
            let width = c.d_f + c.cell_channels();
            let mut feats = vec![0.0f32; order.len() * width];
            for (row, &i) in feats.chunks_exact_mut(width).zip(&order) {
                let slot = h * c.n + i;
                row[..c.d_f].copy_from_slice(&s.map_features[slot * c.d_f..][..c.d_f]);
                if let Some(levels) = c.levels {
                    let [level, kind] = s.map_cells[slot];
                    row[c.d_f + usize::from(level)] = 1.0;
                    row[c.d_f + usize::from(levels) + 1 + usize::from(kind)] = 1.0;
                }
            }
            steps.push((h, feats));
            for &i in &order {
                for (r, v) in pos.iter_mut().zip(s.map_coords[h * c.n + i]) {
                    r.push(p0 + i64::from(v));
                }
            }
        }
        let inputs = ContextInputs { head, steps, pos };
        let cache = self.either(
            |g| Ok(Cache::Gpu(g.input.prefill(&g.backbone, &inputs)?)),
            || {
                let cache = self.input.prefill(&self.backbone, &inputs)?;
                Ok(Cache::Cpu(cache))
            },
        )?;
        let replay = (self.fallback && matches!(cache, Cache::Gpu(_))).then_some(inputs);
        Ok(GlamContext { cache, p0, replay })
    }

    /// Reads a context with visual queries at `query_coords` (`[F, Q]` flattened, Q >= 1) and the
    /// F waypoint queries. Any number of reads may follow one [`Glam::context`]; each query's
    /// answer depends only on the context and that query. Cost: one backbone pass over
    /// `F * (Q + 1)` single tokens against the cached context, in passes of at most
    /// [`READ_QUERIES`] queries per horizon step, so that memory does not grow with Q.
    pub fn read(
        &self,
        ctx: &GlamContext,
        query_coords: &[[i32; 3]],
    ) -> Result<Prediction, ModelError> {
        let c = &self.config;
        if query_coords.is_empty() || !query_coords.len().is_multiple_of(c.f) {
            return Err(ModelError::input(
                "query_coords",
                format!(
                    "has {} coords, expected F * Q with F = {} and Q >= 1",
                    query_coords.len(),
                    c.f
                ),
            ));
        }
        self.check_coords("query_coords", query_coords)?;
        let (q, d) = (query_coords.len() / c.f, c.d_f);
        if q <= READ_QUERIES {
            return self.read_pass(ctx, query_coords);
        }
        let mut whole: Option<Prediction> = None;
        let mut future_map = vec![0.0; c.f * q * d];
        for start in (0..q).step_by(READ_QUERIES) {
            let n = READ_QUERIES.min(q - start);
            let coords: Vec<[i32; 3]> = (0..c.f)
                .flat_map(|f| &query_coords[f * q + start..f * q + start + n])
                .copied()
                .collect();
            let part = self.read_pass(ctx, &coords)?;
            for f in 0..c.f {
                future_map[(f * q + start) * d..(f * q + start + n) * d]
                    .copy_from_slice(&part.future_map[f * n * d..(f + 1) * n * d]);
            }
            // Every pass answers the waypoint queries alike; the first pass's answer is kept.
            whole.get_or_insert(part);
        }
        Ok(Prediction {
            queries: q,
            future_map,
            ..whole.expect("Q > READ_QUERIES: at least one pass")
        })
    }

    /// One pass of [`Glam::read`] over all of `query_coords`, checked by the caller.
    fn read_pass(
        &self,
        ctx: &GlamContext,
        query_coords: &[[i32; 3]],
    ) -> Result<Prediction, ModelError> {
        let (c, hidden) = (&self.config, self.backbone.config.hidden_size);
        let q = query_coords.len() / c.f;
        // 4. Visual queries query_v[f] at P0 + coord; 5. waypoint queries query_w[f] at P0 + f.
        let mut embeds = Vec::with_capacity((c.f * (q + 1)) * hidden);
        let mut pos: [Vec<i64>; 3] = Default::default();
        for (i, coord) in query_coords.iter().enumerate() {
            let f = i / q;
            embeds.extend_from_slice(&self.query_v[f * hidden..(f + 1) * hidden]);
            for (r, v) in pos.iter_mut().zip(coord) {
                r.push(ctx.p0 + i64::from(*v));
            }
        }
        embeds.extend_from_slice(&self.query_w);
        for f in 0..c.f as i64 {
            pos.iter_mut().for_each(|r| r.push(ctx.p0 + f));
        }
        let pos = [&pos[0][..], &pos[1][..], &pos[2][..]];
        fn read_on<B: Backend>(
            backbone: &Backbone<B>,
            heads: &Heads<B>,
            cache: &ContextCache<B>,
            embeds: &[f32],
            pos: [&[i64]; 3],
            (visual, f): (usize, usize),
        ) -> Result<HeadOutputs, ModelError> {
            let hidden = backbone.read_hidden(cache, embeds, pos)?;
            heads.forward(backbone.backend(), &hidden, visual, f)
        }
        let sizes = (c.f * q, c.f);
        let out = match &ctx.cache {
            Cache::Cpu(cache) => read_on(&self.backbone, &self.heads, cache, &embeds, pos, sizes)?,
            Cache::Gpu(cache) => self.either(
                |g| read_on(&g.backbone, &g.heads, cache, &embeds, pos, sizes),
                || match &ctx.replay {
                    Some(inputs) => {
                        let cache = self.input.prefill(&self.backbone, inputs)?;
                        read_on(&self.backbone, &self.heads, &cache, &embeds, pos, sizes)
                    }
                    None => Err(ModelError::input(
                        "context",
                        "made on the GPU, read by a model without a usable one",
                    )),
                },
            )?,
        };
        Ok(Prediction {
            queries: q,
            future_map: out.future_map,
            waypoint_latents: out.waypoint_latents,
            waypoints: out.waypoints,
        })
    }

    /// Context then read, for one sample.
    pub fn predict(&self, s: &Sample, query_coords: &[[i32; 3]]) -> Result<Prediction, ModelError> {
        self.read(&self.context(s)?, query_coords)
    }

    /// Predictions for a batch; an error names the sample.
    pub fn predict_batch(
        &self,
        samples: &[Sample],
        query_coords: &[Vec<[i32; 3]>],
    ) -> Result<Vec<Prediction>, ModelError> {
        samples
            .iter()
            .zip(query_coords)
            .enumerate()
            .map(|(b, (s, q))| {
                self.predict(s, q).map_err(|e| match e {
                    ModelError::Input { name, reason } => ModelError::Input {
                        name,
                        reason: format!("sample {b}: {reason}"),
                    },
                    e => e,
                })
            })
            .collect()
    }

    /// Predictions for a batch read by [`GlamBatch`], and their scores when it has targets: what
    /// `glam predict` writes.
    pub fn run_batch(&self, batch: &GlamBatch) -> Result<GlamOutput, ModelError> {
        let predictions = self.predict_batch(&batch.samples, &batch.query_coords)?;
        let scores = batch
            .targets
            .as_ref()
            .map(|targets| {
                predictions
                    .iter()
                    .zip(targets)
                    .map(|(p, t)| self.score(p, t))
                    .collect::<Result<Vec<_>, _>>()
            })
            .transpose()?;
        Ok(GlamOutput::new(&self.config, &predictions, scores))
    }

    /// The masked losses of paper eq. 5-6 and the decoded waypoint errors of a prediction.
    pub fn score(&self, p: &Prediction, t: &Targets) -> Result<Scores, ModelError> {
        let c = &self.config;
        let loss_map = masked_mse(&p.future_map, &t.target_map, &t.target_mask, c.d_f);
        let u: Vec<f32> = t
            .target_waypoints
            .iter()
            .flat_map(|&w| self.heads.coder.normalize(w))
            .collect();
        let target_latents = self.either(
            |g| g.heads.encode(g.backbone.backend(), &u),
            || self.heads.encode(self.backbone.backend(), &u),
        )?;
        let loss_waypoint = masked_mse(
            &p.waypoint_latents,
            &target_latents,
            &t.waypoint_mask,
            c.d_w,
        );
        let terms = [
            loss_map.map(|l| c.lambda_v * l),
            loss_waypoint.map(|l| c.lambda_w * l),
        ];
        let loss = terms.iter().flatten().copied().reduce(|a, b| a + b);
        let errors = waypoint_errors(&p.waypoints, &t.target_waypoints, &t.waypoint_mask);
        Ok(Scores {
            loss_map,
            loss_waypoint,
            loss,
            translation_error_m: errors.map(|e| e.0),
            heading_error_deg: errors.map(|e| e.1),
        })
    }
}
