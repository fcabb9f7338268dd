//! Offline batch scoring of sample shards (their split and interval from their folders): shards stream one at a time (memory stays bounded by
//! one shard), samples are scored in parallel batches, and a shard that cannot be read is
//! counted as failed while the rest still scores. `part i/n` takes the i-th of n contiguous
//! runs of the sorted shard list, so the outputs of all parts concatenate to the whole.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::model::{Glam, GlamBatch, ModelError};
use crate::sim::Estimate;

/// One sample's result.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ScoreRow {
    pub shard: String,
    pub index: usize,
    pub split: String,
    /// The prediction interval, where the shard's folder says it (`interval-<d>`).
    pub interval: Option<usize>,
    pub loss: Option<f32>,
    pub loss_map: Option<f32>,
    pub loss_waypoint: Option<f32>,
    pub translation_error_m: Option<f32>,
    pub heading_error_deg: Option<f32>,
    pub valid_map_targets: usize,
    pub valid_waypoints: usize,
}

impl ScoreRow {
    pub const CSV_HEADER: &'static str = "shard,index,split,interval,loss,loss_map,loss_waypoint,translation_error_m,heading_error_deg,valid_map_targets,valid_waypoints";

    pub fn csv(&self) -> String {
        let f = |v: Option<f32>| v.map_or(String::new(), |v| format!("{v}"));
        format!(
            "{},{},{},{},{},{},{},{},{},{},{}",
            self.shard,
            self.index,
            self.split,
            self.interval.map_or(String::new(), |d| d.to_string()),
            f(self.loss),
            f(self.loss_map),
            f(self.loss_waypoint),
            f(self.translation_error_m),
            f(self.heading_error_deg),
            self.valid_map_targets,
            self.valid_waypoints
        )
    }
}

/// Every `*.safetensors` under `dir`, at any depth, sorted.
pub fn shard_files(dir: &Path) -> Result<Vec<PathBuf>, std::io::Error> {
    let mut out = vec![];
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d)? {
            let p = e?.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "safetensors") {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// The split and interval of a shard from its folders: `<split>/interval-<d>/shard`, or
/// `<split>/shard`.
fn split_and_interval(path: &Path) -> (String, Option<usize>) {
    let name = |p: Option<&Path>| {
        p.and_then(|p| p.file_name())
            .map_or(String::new(), |s| s.to_string_lossy().into_owned())
    };
    let parent = path.parent();
    let folder = name(parent);
    match folder
        .strip_prefix("interval-")
        .and_then(|d| d.parse().ok())
    {
        Some(d) => (name(parent.and_then(Path::parent)), Some(d)),
        None => (folder, None),
    }
}

/// Part `i` of `n` of `items` (shards, episodes): the i-th contiguous run, the n runs together
/// every item once, in order.
pub fn part<T>(items: &[T], i: usize, n: usize) -> &[T] {
    let len = items.len();
    &items[i * len / n..(i + 1) * len / n]
}

/// Scores `shards` in batches of `batch`; `emit` gets each row in order, `failed` each shard that
/// could not be scored with its error.
pub fn score_shards(
    glam: &Glam,
    shards: &[PathBuf],
    batch: usize,
    emit: &mut dyn FnMut(ScoreRow),
    failed: &mut dyn FnMut(&Path, ModelError),
    progress: &dyn Fn(usize),
) {
    for (k, path) in shards.iter().enumerate() {
        progress(k);
        let b = match GlamBatch::from_file(path, &glam.config, None) {
            Ok(b) => b,
            Err(e) => {
                failed(path, e);
                continue;
            }
        };
        let Some(targets) = b.targets.as_ref() else {
            failed(
                path,
                ModelError::input("targets", "the shard has no targets to score against"),
            );
            continue;
        };
        let (split, interval) = split_and_interval(path);
        let shard = path.to_string_lossy().into_owned();
        let mut rows = Vec::with_capacity(b.samples.len());
        let mut error = None;
        for start in (0..b.samples.len()).step_by(batch.max(1)) {
            let end = (start + batch.max(1)).min(b.samples.len());
            let scored: Result<Vec<_>, ModelError> = (start..end)
                .into_par_iter()
                .map(|i| {
                    let p = glam.predict(&b.samples[i], &b.query_coords[i])?;
                    glam.score(&p, &targets[i]).map(|s| (i, s))
                })
                .collect();
            match scored {
                Ok(s) => rows.extend(s.into_iter().map(|(i, s)| ScoreRow {
                    shard: shard.clone(),
                    index: i,
                    split: split.clone(),
                    interval,
                    loss: s.loss,
                    loss_map: s.loss_map,
                    loss_waypoint: s.loss_waypoint,
                    translation_error_m: s.translation_error_m,
                    heading_error_deg: s.heading_error_deg,
                    valid_map_targets: targets[i].target_mask.iter().filter(|m| **m).count(),
                    valid_waypoints: targets[i].waypoint_mask.iter().filter(|m| **m).count(),
                })),
                Err(e) => {
                    error = Some(e);
                    break;
                }
            }
        }
        match error {
            Some(e) => failed(path, e),
            None => rows.into_iter().for_each(&mut *emit),
        }
    }
    progress(shards.len());
}

/// Running sums for one column: count, sum, sum of squares (so a summary needs no rows kept).
#[derive(Clone, Copy, Debug, Default)]
struct Running {
    n: usize,
    sum: f64,
    sq: f64,
}

impl Running {
    fn add(&mut self, v: Option<f32>) {
        if let Some(v) = v {
            self.n += 1;
            self.sum += f64::from(v);
            self.sq += f64::from(v) * f64::from(v);
        }
    }

    /// The mean with its normal 95% interval, as [`Estimate::of`] gives it.
    fn estimate(&self) -> Estimate {
        if self.n == 0 {
            return Estimate::of(&[]);
        }
        let n = self.n as f64;
        let mean = self.sum / n;
        let var = if self.n > 1 {
            ((self.sq - n * mean * mean) / (n - 1.0)).max(0.0)
        } else {
            0.0
        };
        let h = 1.96 * (var / n).sqrt();
        Estimate {
            mean: mean as f32,
            ci95: [(mean - h) as f32, (mean + h) as f32],
        }
    }
}

/// The summary of scored rows per split and interval, kept as running sums.
#[derive(Clone, Debug, Default)]
pub struct ScoreSummary {
    groups: std::collections::BTreeMap<(String, Option<usize>), (usize, [Running; 5])>,
}

impl ScoreSummary {
    pub fn add(&mut self, r: &ScoreRow) {
        let (n, cols) = self
            .groups
            .entry((r.split.clone(), r.interval))
            .or_default();
        *n += 1;
        for (c, v) in cols.iter_mut().zip([
            r.loss,
            r.loss_map,
            r.loss_waypoint,
            r.translation_error_m,
            r.heading_error_deg,
        ]) {
            c.add(v);
        }
    }

    /// Means with 95% intervals of the defined values of each column, per split and interval.
    pub fn table(&self) -> String {
        let mut out = "| split | interval | samples | loss | loss_map | loss_waypoint | translation error (m) | heading error (deg) |\n|---|---|---|---|---|---|---|---|".to_string();
        for ((s, d), (n, cols)) in &self.groups {
            let f = |c: &Running| {
                let e = c.estimate();
                format!("{:.4} [{:.4}, {:.4}]", e.mean, e.ci95[0], e.ci95[1])
            };
            out += &format!(
                "\n| {s} | {} | {n} | {} | {} | {} | {} | {} |",
                d.map_or("-".into(), |d| d.to_string()),
                f(&cols[0]),
                f(&cols[1]),
                f(&cols[2]),
                f(&cols[3]),
                f(&cols[4])
            );
        }
        out
    }
}
