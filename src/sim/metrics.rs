//! Per-episode metrics as DESIGN.md section 6 defines them, computed by the simulator, and their
//! summary over a set; written as `episodes.jsonl` and `summary.json`.

use std::io::Write;
use std::path::Path;

use super::SimError;

#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeMetrics {
    pub episode: String,
    pub goal: String,
    /// STOP within the budget at a success place.
    pub success: bool,
    /// `success * d0 / max(d0, L)`.
    pub spl: f32,
    /// Geodesic distance from where the episode ended to the nearest success place (m).
    pub distance_to_goal: f32,
    /// d0 (m).
    pub geodesic_distance: f32,
    /// L: the length walked (m).
    pub path_length: f32,
    pub collisions: u32,
    pub steps: u32,
    /// STOP called away from every success place.
    pub false_stop: bool,
    /// The budget ran out without STOP.
    pub timeout: bool,
}

#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    pub agent: String,
    pub episodes: usize,
    pub success: f32,
    pub spl: f32,
    pub distance_to_goal: f32,
    pub path_length: f32,
    /// Collisions per step.
    pub collision_rate: f32,
    pub steps: f32,
    pub false_stop_rate: f32,
    pub timeout_rate: f32,
}

impl Summary {
    pub fn of(agent: &str, m: &[EpisodeMetrics]) -> Self {
        let n = m.len().max(1) as f32;
        let mean = |f: &dyn Fn(&EpisodeMetrics) -> f32| m.iter().map(f).sum::<f32>() / n;
        let steps: u32 = m.iter().map(|e| e.steps).sum();
        Self {
            agent: agent.to_string(),
            episodes: m.len(),
            success: mean(&|e| f32::from(u8::from(e.success))),
            spl: mean(&|e| e.spl),
            distance_to_goal: mean(&|e| e.distance_to_goal),
            path_length: mean(&|e| e.path_length),
            collision_rate: m.iter().map(|e| e.collisions).sum::<u32>() as f32
                / steps.max(1) as f32,
            steps: mean(&|e| e.steps as f32),
            false_stop_rate: mean(&|e| f32::from(u8::from(e.false_stop))),
            timeout_rate: mean(&|e| f32::from(u8::from(e.timeout))),
        }
    }

    /// A Markdown table of the summary.
    pub fn table(&self) -> String {
        format!(
            "| agent | episodes | success | SPL | distance to goal (m) | path length (m) | collisions / step | steps | false stops | timeouts |\n|---|---|---|---|---|---|---|---|---|---|\n| {} | {} | {:.3} | {:.3} | {:.2} | {:.2} | {:.3} | {:.1} | {:.3} | {:.3} |",
            self.agent, self.episodes, self.success, self.spl, self.distance_to_goal, self.path_length,
            self.collision_rate, self.steps, self.false_stop_rate, self.timeout_rate
        )
    }
}

/// Writes `episodes.jsonl` (one line per episode) and `summary.json` into `dir`.
pub fn write_results(
    dir: &Path,
    episodes: &[EpisodeMetrics],
    summary: &Summary,
) -> Result<(), SimError> {
    std::fs::create_dir_all(dir).map_err(|e| SimError::file(dir, e))?;
    let path = dir.join("episodes.jsonl");
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(&path).map_err(|e| SimError::file(&path, e))?,
    );
    for e in episodes {
        let line = serde_json::to_string(e).map_err(|e| SimError::file(&path, e))?;
        writeln!(f, "{line}").map_err(|e| SimError::file(&path, e))?;
    }
    f.flush().map_err(|e| SimError::file(&path, e))?;
    let path = dir.join("summary.json");
    let text = serde_json::to_string_pretty(summary).map_err(|e| SimError::file(&path, e))?;
    std::fs::write(&path, text).map_err(|e| SimError::file(&path, e))
}
