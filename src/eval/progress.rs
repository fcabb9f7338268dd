//! What a run has finished, kept as it goes: one JSON line per episode in `progress.jsonl`, in
//! the order episodes finish, so that an interrupted run can be resumed. Episodes are run
//! independently and deterministically, so a resumed run's results are the uninterrupted run's.

use std::collections::HashMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::sim::Episode;

use super::{EpisodeResult, EvalError};

pub struct ProgressLog {
    path: PathBuf,
    file: Mutex<File>,
}

impl ProgressLog {
    /// The log in `dir`: on `resume`, with the results it already holds for `episodes` (a last
    /// line cut short by the interruption is dropped); otherwise empty.
    pub fn open(
        dir: &Path,
        episodes: &[Episode],
        resume: bool,
    ) -> Result<(Self, HashMap<String, EpisodeResult>), EvalError> {
        let path = dir.join("progress.jsonl");
        let err =
            |e: &dyn std::fmt::Display| EvalError::Progress(format!("{}: {e}", path.display()));
        let mut done = HashMap::new();
        let mut kept = String::new();
        if resume && path.exists() {
            let text = std::fs::read_to_string(&path).map_err(|e| err(&e))?;
            for (line, r) in parse(&path, &text)? {
                if !episodes.iter().any(|e| e.id == r.metrics.episode) {
                    return Err(err(&format!(
                        "line {line}: episode {} is not in this run's episodes",
                        r.metrics.episode
                    )));
                }
                done.insert(r.metrics.episode.clone(), r);
            }
            kept = complete_lines(&text).to_string();
        }
        std::fs::create_dir_all(dir).map_err(|e| err(&e))?;
        std::fs::write(&path, kept).map_err(|e| err(&e))?;
        let file = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|e| err(&e))?;
        Ok((
            Self {
                path,
                file: Mutex::new(file),
            },
            done,
        ))
    }

    /// Joins the results of runs of parts of `episodes` (`glam eval --shard`, a cluster's
    /// chunks), each an agent's folder as [`read_results`] reads it, into the log in `dir`, in
    /// the order of `episodes`; a later [`ProgressLog::open`] with `resume` finds them all done.
    /// An episode in two parts, or in none of `episodes`, is an error naming the folder.
    pub fn merge(dir: &Path, parts: &[PathBuf], episodes: &[Episode]) -> Result<(), EvalError> {
        let mut found: HashMap<String, (EpisodeResult, &Path)> = HashMap::new();
        for part in parts {
            for r in read_results(part)? {
                let id = r.metrics.episode.clone();
                if !episodes.iter().any(|e| e.id == id) {
                    return Err(EvalError::Progress(format!(
                        "{}: episode {id} is not in this run's episodes",
                        part.display()
                    )));
                }
                if let Some((_, other)) = found.insert(id.clone(), (r, part)) {
                    return Err(EvalError::Progress(format!(
                        "episode {id} is in both {} and {}: parts of one run hold disjoint episodes",
                        other.display(),
                        part.display()
                    )));
                }
            }
        }
        let path = dir.join("progress.jsonl");
        let err =
            |e: &dyn std::fmt::Display| EvalError::Progress(format!("{}: {e}", path.display()));
        let mut text = String::new();
        for e in episodes {
            if let Some((r, _)) = found.get(&e.id) {
                text += &(serde_json::to_string(r).map_err(|e| err(&e))? + "\n");
            }
        }
        std::fs::create_dir_all(dir).map_err(|e| err(&e))?;
        std::fs::write(&path, text).map_err(|e| err(&e))
    }

    /// Adds one finished episode, written through at once.
    pub fn append(&self, r: &EpisodeResult) -> Result<(), EvalError> {
        let err = |e: &dyn std::fmt::Display| {
            EvalError::Progress(format!("{}: {e}", self.path.display()))
        };
        let line = serde_json::to_string(r).map_err(|e| err(&e))? + "\n";
        let mut f = self.file.lock().unwrap_or_else(|p| p.into_inner());
        f.write_all(line.as_bytes()).map_err(|e| err(&e))?;
        f.flush().map_err(|e| err(&e))
    }
}

/// The text up to its last newline: a line without one is the one being written when a run was
/// stopped.
fn complete_lines(text: &str) -> &str {
    &text[..text.rfind('\n').map_or(0, |i| i + 1)]
}

/// The results of a log's complete lines, with their line numbers.
fn parse(path: &Path, text: &str) -> Result<Vec<(usize, EpisodeResult)>, EvalError> {
    complete_lines(text)
        .lines()
        .enumerate()
        .map(|(i, line)| {
            serde_json::from_str::<EpisodeResult>(line)
                .map(|r| (i + 1, r))
                .map_err(|e| {
                    EvalError::Progress(format!("{}: line {}: {e}", path.display(), i + 1))
                })
        })
        .collect()
}

/// An agent's results in `dir` (`OUT/AGENT` of `glam eval`): its `episodes.jsonl` when the run
/// finished, else what its `progress.jsonl` holds.
pub fn read_results(dir: &Path) -> Result<Vec<EpisodeResult>, EvalError> {
    let path = ["episodes.jsonl", "progress.jsonl"]
        .iter()
        .map(|f| dir.join(f))
        .find(|p| p.exists())
        .ok_or_else(|| {
            EvalError::Progress(format!(
                "{}: holds neither episodes.jsonl nor progress.jsonl (an agent's folder of `glam eval`)",
                dir.display()
            ))
        })?;
    let text = std::fs::read_to_string(&path)
        .map_err(|e| EvalError::Progress(format!("{}: {e}", path.display())))?;
    Ok(parse(&path, &text)?.into_iter().map(|(_, r)| r).collect())
}
