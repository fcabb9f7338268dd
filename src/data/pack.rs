//! Packing sliced samples into shards and the manifest: one recording's samples after another,
//! each `(split, interval)` its own run of `shard_size`-sample shards, and the manifest's
//! counts, reach and waypoint scales computed from the samples themselves. The one place both
//! `glam slice` and the merge of its parts (`glam slice --merge`) write shards, so that the two
//! give the same files.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::model::GlamBatch;

use super::slicing::{SliceConfig, SlicedSample};
use super::DataError;

/// What the manifest counts of one recording, besides its samples.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RecordingInfo {
    pub recording: PathBuf,
    pub split: String,
    pub scene_seed: u64,
    pub steps: usize,
    /// Its waypoints are the expert's relabelling of an agent's states (`glam record --relabel`).
    pub relabelled: bool,
    /// Metres of one token voxel: what a sample's coords are in.
    pub token_size: f32,
}

/// Counts per split, as the paper reports them.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct SliceStats {
    pub scenes: usize,
    pub episodes: usize,
    pub steps: usize,
    pub samples: usize,
    /// Samples per prediction interval.
    pub per_interval: BTreeMap<usize, usize>,
    pub shards: Vec<PathBuf>,
    /// What the samples reach, in the floor plane from the robot (m, 10th, 50th and 90th
    /// percentiles over samples): each sample's farthest valid map token, and every valid
    /// query (one with a target).
    pub farthest_token_m: [f32; 3],
    pub query_m: [f32; 3],
    /// The share of query slots with a target.
    pub queries_with_target: f32,
    /// The same two of the last horizon step's slots alone: the ones `--reveal` fills, which
    /// stand for what going there reveals (`oracle-map`'s truth, with `--reveal scene`).
    pub last_step_query_m: [f32; 3],
    pub last_step_with_target: f32,
}

/// What slicing did: the counts per split, and the recordings that could not be read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SliceOutcome {
    pub splits: BTreeMap<String, SliceStats>,
    pub failed: Vec<(PathBuf, String)>,
}

/// The distances (m) of the query slots with a target, and the slots counted.
#[derive(Default)]
struct QueryReach {
    with_target: Vec<f32>,
    slots: usize,
}

impl QueryReach {
    fn add(&mut self, queries: &[[i32; 3]], mask: &[bool], metres: impl Fn(&[i32; 3]) -> f32) {
        self.slots += mask.len();
        let valid = queries.iter().zip(mask).filter(|(_, &m)| m);
        self.with_target.extend(valid.map(|(c, _)| metres(c)));
    }

    /// The 10th, 50th and 90th percentiles of the distances, and the share with a target.
    fn summary(self) -> ([f32; 3], f32) {
        let share = self.with_target.len() as f32 / self.slots.max(1) as f32;
        (deciles(self.with_target), share)
    }
}

/// The 10th, 50th and 90th percentiles (0 for none).
fn deciles(mut v: Vec<f32>) -> [f32; 3] {
    v.sort_by(f32::total_cmp);
    [0.1, 0.5, 0.9].map(|p| {
        v.get(((v.len().saturating_sub(1)) as f32 * p).round() as usize)
            .copied()
            .unwrap_or(0.0)
    })
}

fn kind_name(relabelled: bool) -> &'static str {
    if relabelled {
        "relabelled by the expert"
    } else {
        "recorded"
    }
}

/// Per split: each sample's farthest token, every valid query's distance (m), and the last
/// horizon step's query slots.
#[derive(Default)]
struct Reach {
    farthest: Vec<f32>,
    all: QueryReach,
    last: QueryReach,
}

/// A run's samples on their way into shards under `out/<split>/interval-<d>/`.
pub struct Packer<'a> {
    cfg: &'a SliceConfig,
    out: &'a Path,
    stats: BTreeMap<String, SliceStats>,
    failed: Vec<(PathBuf, String)>,
    scenes: BTreeMap<String, BTreeSet<u64>>,
    /// Per `(split, interval)`: the shard being filled and the shards written.
    pending: BTreeMap<(String, usize), (GlamBatch, usize)>,
    reach: BTreeMap<String, Reach>,
    /// The training split's |dx| and |dy| of valid waypoints.
    dx: Vec<f32>,
    dy: Vec<f32>,
    /// The first recording's kind (relabelled or not) and path.
    kind: Option<(bool, PathBuf)>,
}

impl<'a> Packer<'a> {
    pub fn new(cfg: &'a SliceConfig, out: &'a Path) -> Self {
        Self {
            cfg,
            out,
            stats: BTreeMap::new(),
            failed: vec![],
            scenes: BTreeMap::new(),
            pending: BTreeMap::new(),
            reach: BTreeMap::new(),
            dx: vec![],
            dy: vec![],
            kind: None,
        }
    }

    /// A recording that could not be read: listed in the manifest, the rest sliced.
    pub fn fail(&mut self, path: PathBuf, error: String) {
        self.failed.push((path, error));
    }

    /// Counts a recording, whose samples follow with [`Packer::add`]. Learner-visited states
    /// relabelled by the expert are a data set of their own: one run slices recordings of one
    /// kind, so they never merge into an expert manifest.
    pub fn begin(&mut self, info: &RecordingInfo) -> Result<(), DataError> {
        match &self.kind {
            Some((k, first)) if *k != info.relabelled => {
                return Err(DataError::file(
                    &info.recording,
                    format!(
                        "its waypoints are {} but those of {} are {}: slice expert \
                         recordings and relabelled agent recordings (`glam record \
                         --relabel`) apart",
                        kind_name(info.relabelled),
                        first.display(),
                        kind_name(*k)
                    ),
                ));
            }
            Some(_) => {}
            None => self.kind = Some((info.relabelled, info.recording.clone())),
        }
        let st = self.stats.entry(info.split.clone()).or_default();
        self.scenes
            .entry(info.split.clone())
            .or_default()
            .insert(info.scene_seed);
        st.episodes += 1;
        st.steps += info.steps;
        Ok(())
    }

    /// The samples of the recording last begun at `interval`, in order.
    pub fn add(
        &mut self,
        info: &RecordingInfo,
        interval: usize,
        samples: Vec<SlicedSample>,
    ) -> Result<(), DataError> {
        let (cfg, out) = (self.cfg, self.out);
        let split = info.split.as_str();
        let st = self.stats.entry(split.into()).or_default();
        *st.per_interval.entry(interval).or_default() += samples.len();
        st.samples += samples.len();
        let key = (split.to_string(), interval);
        let (batch, count) = self
            .pending
            .entry(key.clone())
            .or_insert_with(|| (empty_batch(cfg.q), 0));
        let reach = self.reach.entry(split.into()).or_default();
        let metres = |c: &[i32; 3]| (c[0] as f32).hypot(c[1] as f32) * info.token_size;
        let tail = (cfg.f - 1) * cfg.q;
        for (sample, queries, targets) in samples {
            reach.farthest.push(
                sample
                    .map_coords
                    .iter()
                    .zip(&sample.map_mask)
                    .filter(|(_, &m)| m)
                    .map(|(c, _)| metres(c))
                    .fold(0.0, f32::max),
            );
            reach.all.add(&queries, &targets.target_mask, metres);
            reach
                .last
                .add(&queries[tail..], &targets.target_mask[tail..], metres);
            if split == "train" {
                for (w, _) in targets
                    .target_waypoints
                    .iter()
                    .zip(&targets.waypoint_mask)
                    .filter(|(_, &m)| m)
                {
                    self.dx.push(w[0].abs());
                    self.dy.push(w[1].abs());
                }
            }
            push(batch, (sample, queries, targets));
            if batch.samples.len() == cfg.shard_size {
                flush(out, &key, batch, count, st)?;
            }
        }
        Ok(())
    }

    /// Writes the last shards and `out/manifest.json`: the counts per split and the waypoint
    /// scales `s_x`, `s_y` from the training split (the 99th percentile of |dx| and |dy|).
    pub fn finish(mut self) -> Result<SliceOutcome, DataError> {
        let (cfg, out) = (self.cfg, self.out);
        for (key, (batch, count)) in self.pending.iter_mut() {
            let st = self
                .stats
                .get_mut(&key.0)
                .expect("a split with a batch has stats");
            flush(out, key, batch, count, st)?;
        }
        for (split, set) in self.scenes {
            if let Some(st) = self.stats.get_mut(&split) {
                st.scenes = set.len();
            }
        }
        for (split, r) in self.reach {
            if let Some(st) = self.stats.get_mut(&split) {
                st.farthest_token_m = deciles(r.farthest);
                (st.query_m, st.queries_with_target) = r.all.summary();
                (st.last_step_query_m, st.last_step_with_target) = r.last.summary();
            }
        }
        let p99 = |mut v: Vec<f32>| {
            v.sort_by(f32::total_cmp);
            v.get(((v.len() as f32 * 0.99) as usize).min(v.len().saturating_sub(1)))
                .copied()
        };
        let scales = match (p99(self.dx), p99(self.dy)) {
            (Some(sx), Some(sy)) => {
                serde_json::json!({ "s_x": sx.max(1e-3), "s_y": sy.max(1e-3), "from": "train" })
            }
            _ => serde_json::Value::Null,
        };
        let failed_json: Vec<_> = self
            .failed
            .iter()
            .map(|(p, e)| serde_json::json!({ "recording": p, "error": e }))
            .collect();
        let mut manifest = settings(cfg);
        let fields = [
            (
                "splits",
                serde_json::to_value(&self.stats).expect("plain data"),
            ),
            ("waypoint_scales", scales),
            (
                "waypoints",
                kind_name(self.kind.is_some_and(|(k, _)| k)).into(),
            ),
            ("failed_recordings", failed_json.into()),
        ];
        for (k, v) in fields {
            manifest[k] = v;
        }
        let path = out.join("manifest.json");
        std::fs::create_dir_all(out).map_err(|e| DataError::file(out, e))?;
        std::fs::write(
            &path,
            serde_json::to_string_pretty(&manifest).expect("plain data") + "\n",
        )
        .map_err(|e| DataError::file(&path, e))?;
        Ok(SliceOutcome {
            splits: self.stats,
            failed: self.failed,
        })
    }
}

/// What a slicing run's samples are made with, as its manifest and its parts record it.
pub fn settings(cfg: &SliceConfig) -> serde_json::Value {
    serde_json::json!({
        "history": cfg.h, "horizon": cfg.f, "queries": cfg.q, "tokens": cfg.n, "d_f": cfg.d_f,
        "intervals": cfg.intervals, "stride": cfg.stride,
        "queries_at": cfg.queries,
        "query_radius": cfg.query_radius, "query_target": cfg.query_target,
        "query_decay": cfg.query_decay,
        "place_spacing": cfg.place_spacing, "place_reach": cfg.place_reach,
        "reveal": cfg.reveal, "zero_where_nothing": cfg.zero_where_nothing,
        "unit_targets": cfg.unit_targets,
    })
}

/// A batch of sliced samples, with targets, to fill with [`push`].
pub(super) fn empty_batch(queries: usize) -> GlamBatch {
    GlamBatch {
        samples: vec![],
        query_coords: vec![],
        targets: Some(vec![]),
        queries,
    }
}

pub(super) fn push(batch: &mut GlamBatch, (sample, queries, targets): SlicedSample) {
    batch.samples.push(sample);
    batch.query_coords.push(queries);
    batch.targets.get_or_insert_with(Vec::new).push(targets);
}

/// Writes `batch` as the next shard of `key` and empties it.
fn flush(
    out: &Path,
    key: &(String, usize),
    batch: &mut GlamBatch,
    count: &mut usize,
    st: &mut SliceStats,
) -> Result<(), DataError> {
    if batch.samples.is_empty() {
        return Ok(());
    }
    let dir = out.join(&key.0).join(format!("interval-{}", key.1));
    std::fs::create_dir_all(&dir).map_err(|e| DataError::file(&dir, e))?;
    let path = dir.join(format!("shard-{:05}.safetensors", *count));
    batch.write(&path)?;
    *count += 1;
    st.shards.push(path);
    batch.samples.clear();
    batch.query_coords.clear();
    batch.targets = Some(vec![]);
    Ok(())
}
