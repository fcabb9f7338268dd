//! `glam slice` on many machines: each slices its part of the recordings (`--shard i/n`) into a
//! part folder, every recording's samples per interval in a file of their own; the merge
//! (`--merge`) packs the parts' samples, in recording order, into the shards and manifest that
//! one machine's `glam slice` writes ([`Packer`]). Shards mix recordings, and the waypoint
//! scales are over all of them, so only the merge can write either.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::model::{GlamBatch, GlamConfig};

use super::pack::{empty_batch, push, settings, Packer, RecordingInfo, SliceOutcome};
use super::slice::{each_recording, for_each_interval, recording_info};
use super::slicing::{SliceConfig, SlicedSample};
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
    if n == 0 || i >= n {
        return Err(DataError::file(
            out,
            format!("part {i}/{n}: expected 0 <= i < n"),
        ));
    }
    let mine = part(recordings, i, n);
    std::fs::create_dir_all(out).map_err(|e| DataError::file(out, e))?;
    let index = out.join(PART_FILE);
    // A part slicing again is not finished until it says so.
    if index.exists() {
        std::fs::remove_file(&index).map_err(|e| DataError::file(&index, e))?;
    }
    let (mut entries, mut samples) = (vec![], 0);
    each_recording(mine, progress, &mut |path, rec| {
        let rec = match rec {
            Ok(r) => r,
            Err(e) => {
                entries.push(Entry::Failed {
                    recording: path.to_path_buf(),
                    error: e.to_string(),
                });
                return Ok(());
            }
        };
        // Named after the recording: the recordings of one run are the files of one folder.
        let stem = path.file_stem().unwrap_or_default().to_string_lossy();
        let mut files = BTreeMap::new();
        for_each_interval(&rec, cfg, tokenize, &mut |interval, s| {
            if s.is_empty() {
                return Ok(());
            }
            samples += s.len();
            let name = format!("{stem}-interval-{interval}.safetensors");
            let mut batch = empty_batch(cfg.q);
            for x in s {
                push(&mut batch, x);
            }
            batch.write(&out.join(&name))?;
            files.insert(interval.to_string(), name);
            Ok(())
        })?;
        entries.push(Entry::Sliced {
            info: recording_info(&rec),
            files,
        });
        Ok(())
    })?;
    let failed = entries
        .iter()
        .filter_map(|e| match e {
            Entry::Failed { recording, error } => Some((recording.clone(), error.clone())),
            Entry::Sliced { .. } => None,
        })
        .collect();
    let p = Part {
        part: [i, n],
        recordings: recordings.len(),
        settings: part_settings(cfg),
        entries,
    };
    let text = serde_json::to_string_pretty(&p).map_err(|e| DataError::file(&index, e))?;
    std::fs::write(&index, text + "\n").map_err(|e| DataError::file(&index, e))?;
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
    let read = read_parts(parts, recordings.len(), &part_settings(cfg))?;
    // Every part's recordings in the merge's order before a shard is written.
    let mut want = recordings.iter();
    for (dir, p) in &read {
        for entry in &p.entries {
            let recording = match entry {
                Entry::Sliced { info, .. } => &info.recording,
                Entry::Failed { recording, .. } => recording,
            };
            match want.next() {
                Some(r) if r == recording => {}
                r => {
                    return Err(DataError::file(
                        &dir.join(PART_FILE),
                        format!(
                            "holds {} where the merge's recordings have {}",
                            recording.display(),
                            r.map_or("none".into(), |r| r.display().to_string())
                        ),
                    ))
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
    let mut packer = Packer::new(cfg, out);
    let mut done = 0;
    for (dir, p) in read {
        for entry in p.entries {
            progress(done, recordings.len());
            done += 1;
            match entry {
                Entry::Failed { recording, error } => packer.fail(recording, error),
                Entry::Sliced { info, files } => {
                    packer.begin(&info)?;
                    for &interval in &cfg.intervals {
                        let samples = match files.get(&interval.to_string()) {
                            Some(name) => part_samples(&dir.join(name), model)?,
                            None => vec![],
                        };
                        packer.add(&info, interval, samples)?;
                    }
                }
            }
        }
    }
    progress(done, recordings.len());
    packer.finish()
}

/// What a part's samples are made with: the manifest's settings and the model's token policy.
/// Read back through JSON, as a part's are, so that floats compare as equals.
fn part_settings(cfg: &SliceConfig) -> serde_json::Value {
    let mut s = settings(cfg);
    s["max_abs_coord"] = cfg.max_abs_coord.into();
    s["token_policy"] = format!("{:?}", cfg.policy).into();
    serde_json::from_str(&s.to_string()).expect("JSON of plain data")
}

/// The part folders' indexes, checked against the run (`recordings` of it, sliced with
/// `ours`) and sorted: one part each of 0..n.
fn read_parts(
    parts: &[PathBuf],
    recordings: usize,
    ours: &serde_json::Value,
) -> Result<Vec<(PathBuf, Part)>, DataError> {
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
        let why = if p.part[1] == 0 || p.part[0] >= p.part[1] {
            format!("is part {}/{}: expected 0 <= i < n", p.part[0], p.part[1])
        } else if &p.settings != ours {
            format!(
                "sliced with other settings than the merge's (theirs {}, ours {ours})",
                p.settings
            )
        } else if p.recordings != recordings {
            format!(
                "a part of a run of {} recordings, the merge's has {recordings}",
                p.recordings
            )
        } else {
            read.push((dir.clone(), p));
            continue;
        };
        return Err(DataError::file(&index, why));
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
    // Each of 0..len(read) once, all below n.
    if read.len() < n {
        let dir = parts.first().map_or(Path::new("."), PathBuf::as_path);
        return Err(DataError::file(
            dir,
            format!("parts {}..{} of {n} are missing", read.len(), n - 1),
        ));
    }
    Ok(read)
}

/// A part's file of one recording's samples at one interval.
fn part_samples(path: &Path, model: &GlamConfig) -> Result<Vec<SlicedSample>, DataError> {
    let b = GlamBatch::from_file(path, model, None)?;
    let targets = b.targets.ok_or_else(|| {
        DataError::file(path, "has no targets (target_map ...): not a part's file")
    })?;
    Ok(b.samples
        .into_iter()
        .zip(b.query_coords)
        .zip(targets)
        .map(|((s, q), t)| (s, q, t))
        .collect())
}
