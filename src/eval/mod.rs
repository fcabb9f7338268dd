//! The evaluation harness: agents run on the same episodes, in parallel and deterministically
//! (each episode gets a fresh simulator and a fresh agent), with per-episode metrics from the
//! simulator, runtime per step by part, summaries with 95% intervals, and paired comparisons.

mod demo;
mod progress;
mod stats;

pub use demo::{return_demo, Demo};
pub use progress::{read_results, ProgressLog};
pub use stats::{bootstrap_mean, mcnemar_exact, BOOTSTRAP_RESAMPLES};

use std::path::Path;
use std::time::Instant;

use rayon::prelude::*;

use crate::nav::{Agent, NavAgent, NavError};
use crate::robot::Environment;
use crate::sim::{
    write_results, Episode, EpisodeMetrics, Estimate, SimConfig, SimError, Simulator, Summary,
};

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("{0}")]
    Progress(String),
    #[error("episode {episode}: {source}")]
    Agent {
        episode: String,
        source: Box<NavError>,
    },
}

/// One episode's outcome for one agent.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct EpisodeResult {
    #[serde(flatten)]
    pub metrics: EpisodeMetrics,
    pub features_ms_per_step: f32,
    pub memory_ms_per_step: f32,
    pub predictor_ms_per_step: f32,
    pub planner_ms_per_step: f32,
    pub simulator_ms_per_step: f32,
    /// How the explorer's choices compare with the nearest frontier's (absent in runs made
    /// before it was kept).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decisions: Option<Decisions>,
    /// What the memory made of the objects and what the loop did with the goal's (absent in
    /// runs made before it was kept).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verification: Option<Verification>,
    #[serde(skip)]
    pub path: Vec<[f32; 2]>,
    #[serde(skip)]
    pub subgoals: Vec<[f32; 2]>,
}

/// An episode's exploration choices judged by the simulator's geodesic distances to the goal,
/// against the nearest reachable frontier at each choice (what nearest-frontier exploration
/// would have taken).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Decisions {
    /// Choices among reachable frontiers.
    pub made: u32,
    /// Of those, the ones other than the nearest frontier.
    pub not_nearest: u32,
    /// Of those (both ends on the simulator's grid), the ones geodesically nearer the goal
    /// than the nearest frontier, and the ones farther.
    pub nearer_goal: u32,
    pub farther_from_goal: u32,
    /// Their mean of the chosen subgoal's geodesic distance to the goal minus the nearest
    /// frontier's (m); negative when the choices lead towards the goal.
    pub mean_extra_to_goal_m: Option<f32>,
    /// How far from the robot the places an asking explorer asks about lie
    /// ([`crate::nav::Decision::asked_m`]): counts in bins of [`ASKED_BIN_M`], the last one
    /// open. Results written before it have none.
    #[serde(default)]
    pub asked_m_histogram: Vec<u32>,
    /// The same of the places its predictor gave a score
    /// ([`crate::nav::Decision::answered_m`]).
    #[serde(default)]
    pub answered_m_histogram: Vec<u32>,
}

/// An episode's landmarks judged by the simulator's objects at its end: how many landmarks
/// each object seen became, and which goal instances the loop gave up on.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Verification {
    /// Objects with a landmark of their own category on them, and those landmarks (a landmark
    /// of a confused label is the votes' concern, `nav/votes.rs`). A landmark is on the
    /// object whose footprint holds most of its surface points, if that is at least half.
    pub instances: u32,
    pub landmarks: u32,
    /// The most landmarks on one object.
    pub most_on_one: u32,
    /// Whether the robot stood on a success place at some step.
    pub reached: bool,
    /// Landmarks on a goal instance given up on at the end, by their votes and by their
    /// features.
    pub goal_rejected_votes: u32,
    pub goal_rejected_features: u32,
}

impl Verification {
    fn judge(agent: &NavAgent, sim: &Simulator, reached: bool) -> Option<Self> {
        let (scene, episode) = sim.scene().zip(sim.episode())?;
        let margin = crate::memory::SURFACE_CELL;
        let on = |l: &crate::memory::Landmark| {
            let n = l.surface.len();
            scene
                .objects
                .iter()
                .map(|o| {
                    let inside = l.surface.values().filter(|p| {
                        let b = &o.bounds;
                        (b.min[0] - margin..=b.max[0] + margin).contains(&p[0])
                            && (b.min[1] - margin..=b.max[1] + margin).contains(&p[1])
                    });
                    (o.id, inside.count())
                })
                .max_by_key(|&(_, k)| k)
                .filter(|&(o, k)| {
                    k > 0
                        && 2 * k >= n
                        && scene
                            .object(o)
                            .is_some_and(|o| crate::memory::same_category(o.category, &l.category))
                })
                .map(|(id, _)| id)
        };
        let mut per: std::collections::BTreeMap<u32, u32> = Default::default();
        let mut out = Self {
            reached,
            ..Self::default()
        };
        let rejected = &agent.state().rejected;
        for l in &agent.memory.landmarks.landmarks {
            let Some(id) = on(l) else { continue };
            *per.entry(id).or_default() += 1;
            if !episode.goal_instances.contains(&id) {
                continue;
            }
            match rejected.iter().find(|r| r.id == l.id).map(|r| r.why) {
                Some(crate::nav::Rejection::Votes) => out.goal_rejected_votes += 1,
                Some(crate::nav::Rejection::Features) => out.goal_rejected_features += 1,
                None => {}
            }
        }
        out.instances = per.len() as u32;
        out.landmarks = per.values().sum();
        out.most_on_one = per.values().copied().max().unwrap_or(0);
        Some(out)
    }
}

/// The width (m) of [`Decisions::asked_m_histogram`]'s bins, of which there are
/// [`ASKED_BINS`].
pub const ASKED_BIN_M: f32 = 0.5;
pub const ASKED_BINS: usize = 41;

impl Decisions {
    fn judge(decisions: &[crate::nav::Decision], sim: &Simulator) -> Option<Self> {
        let (goal, grid) = sim.goal().zip(sim.grid())?;
        let mut out = Self {
            made: decisions.len() as u32,
            ..Self::default()
        };
        let mut extra = vec![];
        let histogram = |of: &dyn Fn(&crate::nav::Decision) -> &[f32]| {
            let mut h = vec![0; ASKED_BINS];
            for m in decisions.iter().flat_map(of) {
                h[((m / ASKED_BIN_M) as usize).min(ASKED_BINS - 1)] += 1;
            }
            h
        };
        out.asked_m_histogram = histogram(&|d| &d.asked_m);
        out.answered_m_histogram = histogram(&|d| &d.answered_m);
        for d in decisions.iter().filter(|d| d.chosen != d.nearest) {
            out.not_nearest += 1;
            let at = |p| goal.distance_near(grid, p);
            let (c, n) = (at(d.chosen), at(d.nearest));
            if c.is_finite() && n.is_finite() {
                out.nearer_goal += u32::from(c < n);
                out.farther_from_goal += u32::from(c > n);
                extra.push(c - n);
            }
        }
        out.mean_extra_to_goal_m =
            (!extra.is_empty()).then(|| extra.iter().sum::<f32>() / extra.len() as f32);
        Some(out)
    }
}

/// Makes the agent for an episode, given the simulator just reset to it.
pub type MakeAgent<'a> = dyn Fn(&Simulator) -> Result<NavAgent, NavError> + Sync + 'a;

/// One step of an episode, as the agent saw it and as the simulator knows it (`glam eval
/// --trace`): what to read when an episode fails.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TraceStep {
    pub step: u32,
    /// x, y (m), yaw (radians), before the action.
    pub pose: [f32; 3],
    pub action: crate::robot::Action,
    pub mode: crate::nav::Mode,
    pub subgoal: Option<[f32; 2]>,
    /// The verified goal landmark: id, category, confidence, observations, distance (m) to
    /// its nearest surface point, and its label votes.
    pub target: Option<TraceTarget>,
    /// Detections with the goal's label in this observation.
    pub goal_detections: usize,
    /// Every landmark with the goal's category, as the target is given.
    pub goal_landmarks: Vec<TraceTarget>,
    /// The goal landmarks given up on so far, with their evidence.
    pub rejected: Vec<crate::nav::Rejected>,
    /// What the agent does not know: the geodesic distance to the goal, whether it stands on a
    /// success place and whether a goal instance is in sight.
    pub distance_to_goal: f32,
    pub at_goal: bool,
    pub goal_in_sight: bool,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct TraceTarget {
    pub id: u64,
    pub category: String,
    pub confidence: f32,
    pub observations: u32,
    pub distance: f32,
    pub votes: crate::nav::Tally,
    /// What the simulator knows: the categories of the objects within 0.3 m of its centroid
    /// in the floor plane, nearest first (a goal landmark on a monitor on a desk says
    /// "monitor", "desk").
    pub on: Vec<&'static str>,
}

/// Where each episode's trace goes, when one is kept: `dir/<episode>.jsonl`.
pub type TraceDir<'a> = Option<&'a Path>;

fn trace_step(
    sim: &Simulator,
    agent: &NavAgent,
    obs: &crate::robot::Observation,
    action: crate::robot::Action,
    goal: &str,
) -> TraceStep {
    let state = agent.state();
    let p = obs.pose;
    let describe = |l: &crate::memory::Landmark| TraceTarget {
        id: l.id,
        category: l.category.clone(),
        confidence: l.confidence,
        observations: l.observations,
        distance: l.surface_distance(p.x, p.y),
        votes: agent.tally(l.id),
        on: sim.scene().map_or(vec![], |scene| {
            let [x, y] = [l.centroid[0], l.centroid[1]];
            let mut near: Vec<(&'static str, f32)> = (scene.objects.iter())
                .map(|o| (o.category, o.bounds.distance_2d(x, y)))
                .filter(|&(_, d)| d <= 0.3)
                .collect();
            near.sort_by(|a, b| a.1.total_cmp(&b.1));
            near.into_iter().map(|(c, _)| c).collect()
        }),
    };
    TraceStep {
        step: obs.step,
        pose: [p.x, p.y, p.yaw],
        action,
        mode: state.mode,
        subgoal: state.subgoal,
        target: state.verified.as_ref().map(&describe),
        goal_landmarks: agent
            .memory
            .landmarks
            .landmarks
            .iter()
            .filter(|l| crate::memory::same_category(&l.category, goal))
            .map(&describe)
            .collect(),
        goal_detections: obs
            .detections
            .iter()
            .filter(|d| crate::memory::same_category(&d.category, goal))
            .count(),
        rejected: state.rejected.clone(),
        distance_to_goal: sim.metrics().distance_to_goal,
        at_goal: sim.at_goal(),
        goal_in_sight: sim.goal_in_sight(),
    }
}

/// Runs `agent` on one episode; `keep` is called with the episode, the finished agent and the
/// simulator (for pictures); with `trace`, each step is written there.
pub fn run_episode(
    make: &MakeAgent,
    episode: &Episode,
    config: SimConfig,
    keep: &(dyn Fn(&Episode, &NavAgent, &Simulator) + Sync),
    trace: TraceDir,
) -> Result<EpisodeResult, EvalError> {
    let err = |source| EvalError::Agent {
        episode: episode.id.clone(),
        source: Box::new(source),
    };
    let mut sim = Simulator::new(config);
    let start = Instant::now();
    let mut obs = sim.reset(episode)?;
    let mut sim_s = start.elapsed().as_secs_f64();
    let mut agent = make(&sim).map_err(err)?;
    agent.reset(&episode.goal).map_err(err)?;
    let mut trail = vec![];
    let mut reached = false;
    while !obs.done {
        reached |= sim.at_goal();
        let action = agent.act(&obs).map_err(err)?;
        if trace.is_some() {
            trail.push(trace_step(&sim, &agent, &obs, action, &episode.goal));
        }
        let t = Instant::now();
        obs = sim.step(action)?;
        sim_s += t.elapsed().as_secs_f64();
    }
    let mut metrics = sim.metrics();
    let steps = f64::from(metrics.steps.max(1));
    metrics.ms_per_step = (start.elapsed().as_secs_f64() * 1e3 / steps) as f32;
    let t = agent.timings();
    keep(episode, &agent, &sim);
    if let Some(dir) = trace {
        let path = dir.join(format!("{}.jsonl", episode.id));
        let lines: String = trail
            .iter()
            .map(|s| serde_json::to_string(s).map(|l| l + "\n"))
            .collect::<Result<_, _>>()
            .map_err(|e| SimError::file(&path, e))?;
        std::fs::write(&path, lines).map_err(|e| SimError::file(&path, e))?;
    }
    Ok(EpisodeResult {
        features_ms_per_step: (t.features_ms / steps) as f32,
        memory_ms_per_step: (t.memory_ms / steps) as f32,
        predictor_ms_per_step: (t.predictor_ms / steps) as f32,
        planner_ms_per_step: (t.planner_ms / steps) as f32,
        simulator_ms_per_step: (sim_s * 1e3 / steps) as f32,
        decisions: Decisions::judge(&agent.decisions, &sim),
        verification: Verification::judge(&agent, &sim, reached || sim.at_goal()),
        metrics,
        path: sim.path().to_vec(),
        subgoals: agent.subgoals.clone(),
    })
}

/// Runs every episode on `workers` threads; results come in episode order. `progress` is told
/// of each finished episode (an error from it ends the run).
pub fn run(
    make: &MakeAgent,
    episodes: &[Episode],
    config: SimConfig,
    workers: usize,
    progress: &(dyn Fn(&EpisodeResult) -> Result<(), EvalError> + Sync),
    keep: &(dyn Fn(&Episode, &NavAgent, &Simulator) + Sync),
    trace: TraceDir,
) -> Result<Vec<EpisodeResult>, EvalError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(workers.max(1))
        .build()
        .map_err(|e| EvalError::Agent {
            episode: "-".into(),
            source: Box::new(NavError::Agent(format!("thread pool: {e}"))),
        })?;
    pool.install(|| {
        episodes
            .par_iter()
            .map(|ep| {
                let r = run_episode(make, ep, config, keep, trace)?;
                progress(&r)?;
                Ok(r)
            })
            .collect()
    })
}

/// The summary of one agent's results, with the runtime split, as `summary.json` holds it.
pub fn summary_json(agent: &str, results: &[EpisodeResult]) -> (Summary, serde_json::Value) {
    let metrics: Vec<EpisodeMetrics> = results.iter().map(|r| r.metrics.clone()).collect();
    let s = Summary::of(agent, &metrics);
    let mut json = s.to_json();
    type Part = (&'static str, fn(&EpisodeResult) -> f32);
    let parts: [Part; 5] = [
        ("features_ms", |r| r.features_ms_per_step),
        ("memory_ms", |r| r.memory_ms_per_step),
        ("predictor_ms", |r| r.predictor_ms_per_step),
        ("planner_ms", |r| r.planner_ms_per_step),
        ("simulator_ms", |r| r.simulator_ms_per_step),
    ];
    for (k, f) in parts {
        let e = Estimate::of(&results.iter().map(f).collect::<Vec<_>>());
        json[k] = e.mean.into();
        json[format!("{k}_ci95")] = serde_json::json!(e.ci95);
    }
    // Where an asking explorer asks, and where its predictor answers, pooled over the
    // episodes: the 10th, 50th and 90th percentiles, at their bins' centres.
    let of = |h: fn(&Decisions) -> &[u32]| {
        let mut pooled = vec![0u64; ASKED_BINS];
        for d in results.iter().filter_map(|r| r.decisions.as_ref()) {
            for (p, &c) in pooled.iter_mut().zip(h(d)) {
                *p += u64::from(c);
            }
        }
        let total: u64 = pooled.iter().sum();
        (total > 0).then(|| {
            let at = |q: f64| {
                let mut seen = 0;
                let bin = pooled
                    .iter()
                    .position(|&c| {
                        seen += c;
                        seen as f64 >= q * total as f64
                    })
                    .unwrap_or(ASKED_BINS - 1);
                (bin as f32 + 0.5) * ASKED_BIN_M
            };
            serde_json::json!([at(0.1), at(0.5), at(0.9)])
        })
    };
    if let Some(m) = of(|d| &d.asked_m_histogram) {
        json["asked_m"] = m;
    }
    if let Some(m) = of(|d| &d.answered_m_histogram) {
        json["answered_m"] = m;
    }
    // Landmarks per object seen, pooled; and the episodes lost with a goal instance given up on.
    let judged: Vec<(&Verification, bool)> = results
        .iter()
        .filter_map(|r| r.verification.as_ref().map(|v| (v, r.metrics.success)))
        .collect();
    if !judged.is_empty() {
        let sum = |f: fn(&Verification) -> u32| judged.iter().map(|(v, _)| f(v)).sum::<u32>();
        let lost = |f: fn(&Verification) -> u32| {
            let n = judged.iter().filter(|(v, ok)| !ok && f(v) > 0).count();
            n as f64 / judged.len() as f64
        };
        json["landmarks_per_object"] =
            (f64::from(sum(|v| v.landmarks)) / f64::from(sum(|v| v.instances).max(1))).into();
        json["most_landmarks_on_one_object"] =
            judged.iter().map(|(v, _)| v.most_on_one).max().into();
        json["lost_to_votes"] = lost(|v| v.goal_rejected_votes).into();
        json["lost_to_features"] = lost(|v| v.goal_rejected_features).into();
    }
    (s, json)
}

/// Writes `episodes.jsonl` (metrics and runtime split per episode) and `summary.json` of one
/// agent into `dir`.
pub fn write(dir: &Path, agent: &str, results: &[EpisodeResult]) -> Result<Summary, SimError> {
    let (summary, json) = summary_json(agent, results);
    write_results(dir, results, &json)?;
    Ok(summary)
}

/// Two agents on the same episodes.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Paired {
    pub a: String,
    pub b: String,
    pub episodes: usize,
    pub both_succeed: usize,
    pub only_a: usize,
    pub only_b: usize,
    pub neither: usize,
    /// The exact McNemar test's two-sided p-value on `only_a` against `only_b`.
    pub mcnemar_p: f64,
    /// SPL of a minus SPL of b over all episodes, with its paired bootstrap 95% interval.
    pub spl_difference: Estimate,
    /// The same on the episodes both succeed in.
    pub spl_difference_common: Estimate,
}

/// `a`'s results against `b`'s, episode by episode (both in the same episode order).
pub fn paired(a: &str, ra: &[EpisodeResult], b: &str, rb: &[EpisodeResult]) -> Paired {
    let (mut counts, mut common, mut all) = ([0usize; 4], vec![], vec![]);
    for (x, y) in ra.iter().zip(rb) {
        let (x, y) = (&x.metrics, &y.metrics);
        debug_assert_eq!(x.episode, y.episode);
        let d = x.spl - y.spl;
        counts[match (x.success, y.success) {
            (true, true) => {
                common.push(d);
                0
            }
            (true, false) => 1,
            (false, true) => 2,
            (false, false) => 3,
        }] += 1;
        all.push(d);
    }
    let [both_succeed, only_a, only_b, neither] = counts;
    Paired {
        a: a.into(),
        b: b.into(),
        episodes: all.len(),
        both_succeed,
        only_a,
        only_b,
        neither,
        mcnemar_p: mcnemar_exact(only_a, only_b),
        spl_difference: bootstrap_mean(&all, BOOTSTRAP_RESAMPLES, 0),
        spl_difference_common: bootstrap_mean(&common, BOOTSTRAP_RESAMPLES, 1),
    }
}

impl Paired {
    /// The table of pairs, as `glam eval` prints it.
    pub fn table(pairs: &[Paired]) -> String {
        let mut t = String::from(
            "| a vs b | both succeed | only a | only b | neither | McNemar p | SPL a - b [95% paired bootstrap] | on common successes |\n|---|---|---|---|---|---|---|---|",
        );
        for p in pairs {
            let e = |e: &Estimate| format!("{:+.3} [{:+.3}, {:+.3}]", e.mean, e.ci95[0], e.ci95[1]);
            t += &format!(
                "\n| {} vs {} | {} | {} | {} | {} | {:.3} | {} | {} |",
                p.a,
                p.b,
                p.both_succeed,
                p.only_a,
                p.only_b,
                p.neither,
                p.mcnemar_p,
                e(&p.spl_difference),
                e(&p.spl_difference_common)
            );
        }
        t
    }
}
