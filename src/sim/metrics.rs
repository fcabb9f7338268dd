//! Per-episode metrics as docs/design.md section 6 defines them, computed by the environment, and
//! their summary over a set with 95% intervals; written as `episodes.jsonl` and `summary.json`
//! (the format of every command that runs episodes).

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
    /// The length walked when a goal instance first came in sight (m); None if it never did.
    pub path_to_first_target: Option<f32>,
    pub collisions: u32,
    pub steps: u32,
    /// STOP called away from every success place.
    pub false_stop: bool,
    /// The budget ran out without STOP.
    pub timeout: bool,
    /// Wall time per step (agent and environment), filled in by whoever runs the episode.
    pub ms_per_step: f32,
}

/// A mean with its 95% interval (normal approximation: mean -+ 1.96 s / sqrt(n)).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Estimate {
    pub mean: f32,
    pub ci95: [f32; 2],
}

impl Estimate {
    pub fn of(values: &[f32]) -> Self {
        let n = values.len();
        if n == 0 {
            return Self {
                mean: f32::NAN,
                ci95: [f32::NAN; 2],
            };
        }
        let mean = values.iter().map(|&v| f64::from(v)).sum::<f64>() / n as f64;
        let var = if n > 1 {
            values
                .iter()
                .map(|&v| (f64::from(v) - mean).powi(2))
                .sum::<f64>()
                / (n - 1) as f64
        } else {
            0.0
        };
        let h = 1.96 * (var / n as f64).sqrt();
        Self {
            mean: mean as f32,
            ci95: [(mean - h) as f32, (mean + h) as f32],
        }
    }
}

/// The summary of a set of episodes; `summary.json` holds each value as a number and its
/// interval beside it (`spl` and `spl_ci95`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    pub agent: String,
    pub episodes: usize,
    pub success_rate: Estimate,
    pub spl: Estimate,
    pub distance_to_goal_m: Estimate,
    pub path_length_m: Estimate,
    /// Over the episodes in which a goal instance came in sight.
    pub path_to_first_target_m: Estimate,
    /// Collisions per step, per episode.
    pub collision_rate: Estimate,
    pub timeout_rate: Estimate,
    pub false_stop_rate: Estimate,
    pub steps: Estimate,
    pub ms_per_step: Estimate,
}

impl Summary {
    pub fn of(agent: &str, m: &[EpisodeMetrics]) -> Self {
        let est =
            |f: &dyn Fn(&EpisodeMetrics) -> f32| Estimate::of(&m.iter().map(f).collect::<Vec<_>>());
        let flag = |b: bool| f32::from(u8::from(b));
        let seen: Vec<f32> = m.iter().filter_map(|e| e.path_to_first_target).collect();
        Self {
            agent: agent.to_string(),
            episodes: m.len(),
            success_rate: est(&|e| flag(e.success)),
            spl: est(&|e| e.spl),
            distance_to_goal_m: est(&|e| e.distance_to_goal),
            path_length_m: est(&|e| e.path_length),
            path_to_first_target_m: Estimate::of(&seen),
            collision_rate: est(&|e| e.collisions as f32 / e.steps.max(1) as f32),
            timeout_rate: est(&|e| flag(e.timeout)),
            false_stop_rate: est(&|e| flag(e.false_stop)),
            steps: est(&|e| e.steps as f32),
            ms_per_step: est(&|e| e.ms_per_step),
        }
    }

    fn fields(&self) -> [(&'static str, &Estimate); 10] {
        [
            ("success_rate", &self.success_rate),
            ("spl", &self.spl),
            ("distance_to_goal_m", &self.distance_to_goal_m),
            ("path_length_m", &self.path_length_m),
            ("path_to_first_target_m", &self.path_to_first_target_m),
            ("collision_rate", &self.collision_rate),
            ("timeout_rate", &self.timeout_rate),
            ("false_stop_rate", &self.false_stop_rate),
            ("steps", &self.steps),
            ("ms_per_step", &self.ms_per_step),
        ]
    }

    /// `summary.json`: `agent`, `episodes`, and per metric its value and `<metric>_ci95`.
    pub fn to_json(&self) -> serde_json::Value {
        let mut o = serde_json::Map::new();
        o.insert("agent".into(), self.agent.clone().into());
        o.insert("episodes".into(), self.episodes.into());
        for (k, e) in self.fields() {
            o.insert(k.into(), e.mean.into());
            o.insert(format!("{k}_ci95"), serde_json::json!(e.ci95));
        }
        serde_json::Value::Object(o)
    }

    /// Markdown table rows: the header, then one row; [`Self::row`] alone adds agents below.
    pub fn table(&self) -> String {
        format!(
            "| agent | episodes | success | SPL | distance to goal (m) | path (m) | path to first target (m) | collisions / step | false stops | timeouts | steps | ms / step |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n{}",
            self.row()
        )
    }

    pub fn row(&self) -> String {
        let f = |e: &Estimate, p: usize| {
            format!("{:.p$} [{:.p$}, {:.p$}]", e.mean, e.ci95[0], e.ci95[1])
        };
        format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            self.agent,
            self.episodes,
            f(&self.success_rate, 3),
            f(&self.spl, 3),
            f(&self.distance_to_goal_m, 2),
            f(&self.path_length_m, 2),
            f(&self.path_to_first_target_m, 2),
            f(&self.collision_rate, 3),
            f(&self.false_stop_rate, 3),
            f(&self.timeout_rate, 3),
            f(&self.steps, 1),
            f(&self.ms_per_step, 2),
        )
    }
}

/// Writes `episodes.jsonl` (one line per episode) and `summary.json` into `dir`.
pub fn write_results<E: serde::Serialize>(
    dir: &Path,
    episodes: &[E],
    summary: &serde_json::Value,
) -> Result<(), SimError> {
    std::fs::create_dir_all(dir).map_err(|e| SimError::file(dir, e))?;
    let path = dir.join("episodes.jsonl");
    let file = std::fs::File::create(&path).map_err(|e| SimError::file(&path, e))?;
    let mut f = std::io::BufWriter::new(file);
    for e in episodes {
        let line = serde_json::to_string(e).map_err(|e| SimError::file(&path, e))?;
        writeln!(f, "{line}").map_err(|e| SimError::file(&path, e))?;
    }
    f.flush().map_err(|e| SimError::file(&path, e))?;
    let path = dir.join("summary.json");
    let text = serde_json::to_string_pretty(summary).map_err(|e| SimError::file(&path, e))?;
    std::fs::write(&path, text + "\n").map_err(|e| SimError::file(&path, e))
}
