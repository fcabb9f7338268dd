//! `glam slice` on many machines: each slices its part of the recordings (`--shard i/n`) into a
//! part folder, every recording's samples per interval in a file of their own; the merge
//! (`--merge`) packs the parts' samples, in recording order, into the shards and manifest that
//! one machine's `glam slice` writes ([`Packer`]). Shards mix recordings, and the waypoint
//! scales are over all of them, so only the merge can write either.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::model::{GlamBatch, GlamConfig};

use super::pack::{settings, Packer, RecordingInfo, SliceOutcome};
use super::slice::{each_recording, for_each_interval, recording_info, SliceConfig};
use super::{part, DataError};

/// A part folder's index, written last: a folder without it is not a finished part.
const PART_FILE: &str = "part.json";

#[derive(serde::Serialize, serde::Deserialize)]
struct Part {
    /// `[i, n]`: the part's `--shard`.
    part: [usize; 2],
    /// All the run's recordings, in every part.
    recordings: usize,
    settings: serde_json::Value,
    entries: Vec<Entry>,
}

#[derive(serde::Serialize, serde::Deserialize)]
#[serde(untagged)]
enum Entry {
    Sliced {
        #[serde(flatten)]
        info: RecordingInfo,
        /// Per interval with samples (its steps, a string: JSON's keys are), their file in
        /// the part folder.
        files: BTreeMap<String, String>,
    },
    Failed {
        recording: PathBuf,
        error: String,
    },
}

/// What a part holds.
pub struct PartOutcome {
    pub recordings: usize,
    pub samples: usize,
    pub failed: Vec<(PathBuf, String)>,
}

/// Slices part `i` of `n` of `recordings` (all the run's, in order: [`part`] cuts them) into
/// the part folder `out`.
pub fn slice_part(
    recordings: &[PathBuf],
    (i, n): (usize, usize),
    cfg: &SliceConfig,
    tokenize: &dyn Fn(&str) -> Result<Vec<i64>, DataError>,
    out: &Path,
    progress: &dyn Fn(usize, usize),
) -> Result<PartOutcome, DataError> {
    let mine = part(recordings, i, n);
    let first = i * recordings.len() / n;
    std::fs::create_dir_all(out).map_err(|e| DataError::file(out, e))?;
    let index = out.join(PART_FILE);
    // A part slicing again is not finished until it says so.
    if index.exists() {
        std::fs::remove_file(&index).map_err(|e| DataError::file(&index, e))?;
    }
    let (mut entries, mut samples, mut failed) = (vec![], 0, vec![]);
    let mut k = first;
    each_recording(mine, progress, &mut |path, rec| {
        let rec = match rec {
            Ok(r) => r,
            Err(e) => {
                failed.push((path.to_path_buf(), e.to_string()));
                entries.push(Entry::Failed {
                    recording: path.to_path_buf(),
                    error: e.to_string(),
                });
                k += 1;
                return Ok(());
            }
        };
        let mut files = BTreeMap::new();
        for_each_interval(&rec, cfg, tokenize, &mut |interval, s| {
            if s.is_empty() {
                return Ok(());
            }
            samples += s.len();
            let name = format!("{k:05}-interval-{interval}.safetensors");
            let mut batch = GlamBatch {
                samples: Vec::with_capacity(s.len()),
                query_coords: Vec::with_capacity(s.len()),
                targets: Some(Vec::with_capacity(s.len())),
                queries: cfg.q,
            };
            for (sample, queries, targets) in s {
                batch.samples.push(sample);
                batch.query_coords.push(queries);
                batch.targets.get_or_insert_with(Vec::new).push(targets);
            }
            batch.write(&out.join(&name))?;
            files.insert(interval.to_string(), name);
            Ok(())
        })?;
        entries.push(Entry::Sliced {
            info: recording_info(&rec),
            files,
        });
        k += 1;
        Ok(())
    })?;
    let p = Part {
        part: [i, n],
        recordings: recordings.len(),
        settings: settings(cfg),
        entries,
    };
    std::fs::write(
        &index,
        serde_json::to_string_pretty(&p).expect("plain data") + "\n",
    )
    .map_err(|e| DataError::file(&index, e))?;
    Ok(PartOutcome {
        recordings: mine.len(),
        samples,
        failed,
    })
}

/// Packs the part folders of one run into `out` as one machine's [`super::slice`] of
/// `recordings` would. Refuses parts sliced with other settings or of other recordings, a part
/// missing or given twice, and a part not finished, naming the folder.
pub fn merge_parts(
    parts: &[PathBuf],
    recordings: &[PathBuf],
    cfg: &SliceConfig,
    model: &GlamConfig,
    out: &Path,
    progress: &dyn Fn(usize, usize),
) -> Result<SliceOutcome, DataError> {
    let ours = settings(cfg);
    let mut read: Vec<(PathBuf, Part)> = vec![];
    for dir in parts {
        let index = dir.join(PART_FILE);
        let text = std::fs::read_to_string(&index).map_err(|e| {
            DataError::file(
                &index,
                format!("{e}: not a finished `glam slice --shard` part"),
            )
        })?;
        let p: Part = serde_json::from_str(&text).map_err(|e| DataError::file(&index, e))?;
        if p.settings != ours {
            return Err(DataError::file(
                &index,
                format!(
                    "sliced with other settings than the merge's (theirs {}, ours {ours})",
                    p.settings
                ),
            ));
        }
        if p.recordings != recordings.len() {
            return Err(DataError::file(
                &index,
                format!(
                    "a part of a run of {} recordings, the merge's has {}",
                    p.recordings,
                    recordings.len()
                ),
            ));
        }
        read.push((dir.clone(), p));
    }
    read.sort_by_key(|(_, p)| p.part[0]);
    let n = read.first().map_or(1, |(_, p)| p.part[1]);
    for (k, (dir, p)) in read.iter().enumerate() {
        let [i, of] = p.part;
        // Sorted by i: a part given twice shows as i < k, a part missing as i > k.
        let why = if of != n {
            format!("is part {i}/{of}, the others are of {n}")
        } else if i < k {
            format!("is part {i}/{n} again")
        } else if i > k {
            format!("is part {i}/{n}, but part {k}/{n} is missing")
        } else {
            continue;
        };
        return Err(DataError::file(dir, why));
    }
    if read.len() != n {
        return Err(DataError::file(
            out,
            format!("parts {}..{} of {n} are missing", read.len(), n - 1),
        ));
    }
    let mut packer = Packer::new(cfg, out);
    let mut done = 0;
    let mut want = recordings.iter();
    for (dir, p) in read {
        for entry in p.entries {
            progress(done, recordings.len());
            done += 1;
            let recording = match &entry {
                Entry::Sliced { info, .. } => &info.recording,
                Entry::Failed { recording, .. } => recording,
            };
            if want.next() != Some(recording) {
                return Err(DataError::file(
                    &dir.join(PART_FILE),
                    format!(
                        "holds {} where the merge's recordings have {}",
                        recording.display(),
                        recordings
                            .get(done - 1)
                            .map_or("none".into(), |r| r.display().to_string())
                    ),
                ));
            }
            match entry {
                Entry::Failed { recording, error } => packer.fail(recording, error),
                Entry::Sliced { info, files } => {
                    packer.begin(&info)?;
                    for &interval in &cfg.intervals {
                        let samples = match files.get(&interval.to_string()) {
                            Some(name) => {
                                let b = GlamBatch::from_file(&dir.join(name), model, None)?;
                                let targets = b.targets.unwrap_or_default();
                                b.samples
                                    .into_iter()
                                    .zip(b.query_coords)
                                    .zip(targets)
                                    .map(|((s, q), t)| (s, q, t))
                                    .collect()
                            }
                            None => vec![],
                        };
                        packer.add(&info, interval, samples)?;
                    }
                }
            }
        }
    }
    if let Some(missing) = want.next() {
        return Err(DataError::file(
            missing,
            "in the merge's recordings but in none of its parts",
        ));
    }
    progress(done, recordings.len());
    packer.finish()
}
