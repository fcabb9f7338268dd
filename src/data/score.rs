//! Offline batch scoring of sample shards: shards stream one at a time (memory stays bounded by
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
    pub loss: Option<f32>,
    pub loss_map: Option<f32>,
    pub loss_waypoint: Option<f32>,
    pub translation_error_m: Option<f32>,
    pub heading_error_deg: Option<f32>,
    pub valid_map_targets: usize,
    pub valid_waypoints: usize,
}

impl ScoreRow {
    pub const CSV_HEADER: &'static str = "shard,index,split,loss,loss_map,loss_waypoint,translation_error_m,heading_error_deg,valid_map_targets,valid_waypoints";

    pub fn csv(&self) -> String {
        let f = |v: Option<f32>| v.map_or(String::new(), |v| format!("{v}"));
        format!(
            "{},{},{},{},{},{},{},{},{},{}",
            self.shard,
            self.index,
            self.split,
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

/// Every `*.safetensors` under `dir` (one level of split folders, or flat), sorted.
pub fn shard_files(dir: &Path) -> Result<Vec<PathBuf>, std::io::Error> {
    let mut out = vec![];
    for e in std::fs::read_dir(dir)? {
        let p = e?.path();
        if p.is_dir() {
            for f in std::fs::read_dir(&p)? {
                let f = f?.path();
                if f.extension().is_some_and(|x| x == "safetensors") {
                    out.push(f);
                }
            }
        } else if p.extension().is_some_and(|x| x == "safetensors") {
            out.push(p);
        }
    }
    out.sort();
    Ok(out)
}

/// Part `i` of `n` of `shards`: the i-th contiguous run.
pub fn part(shards: &[PathBuf], i: usize, n: usize) -> &[PathBuf] {
    let len = shards.len();
    &shards[i * len / n..(i + 1) * len / n]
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
        let split = path
            .parent()
            .and_then(|p| p.file_name())
            .map_or(String::new(), |s| s.to_string_lossy().into_owned());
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

/// Means with 95% intervals of the defined values of each column, per split.
pub fn summary_table(rows: &[ScoreRow]) -> String {
    let mut splits: Vec<&str> = rows.iter().map(|r| r.split.as_str()).collect();
    splits.sort_unstable();
    splits.dedup();
    let mut out = "| split | samples | loss | loss_map | loss_waypoint | translation error (m) | heading error (deg) |\n|---|---|---|---|---|---|---|".to_string();
    for s in splits {
        let r: Vec<&ScoreRow> = rows.iter().filter(|r| r.split == s).collect();
        let col = |f: &dyn Fn(&ScoreRow) -> Option<f32>| {
            let e = Estimate::of(&r.iter().filter_map(|x| f(x)).collect::<Vec<_>>());
            format!("{:.4} [{:.4}, {:.4}]", e.mean, e.ci95[0], e.ci95[1])
        };
        out += &format!(
            "\n| {s} | {} | {} | {} | {} | {} | {} |",
            r.len(),
            col(&|x| x.loss),
            col(&|x| x.loss_map),
            col(&|x| x.loss_waypoint),
            col(&|x| x.translation_error_m),
            col(&|x| x.heading_error_deg)
        );
    }
    out
}
