//! `glam eval`: agents on the same simulator episodes, with the metrics table, per-episode
//! results, summaries with intervals, paired comparisons and pictures.

use std::error::Error;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use super::BackendChoice;
use crate::eval::{paired, run, write, Paired, ProgressLog};
use crate::model::{FeatureSource, Glam, SharedEncoder};
use crate::nav::{
    build_agent, memory_sizes, AgentConfig, AgentKind, NavAgent, NavError, PlaceScore,
};
use crate::sim::{
    episode_png, generate, EpisodeSet, Homes, SimConfig, Simulator, Split, SyntheticFeatures,
};

#[derive(clap::Args)]
pub struct Args {
    /// Agents, comma-separated: glam (GLaM Nav: retrieved candidates and GLaM's predictions in
    /// one choice), glam-waypoints and glam-map (one output each), frontier (nearest frontier), vlfm (frontiers by a value map, VLFM-style),
    /// retrieval (remembered candidates best-first, BSC-Nav-style), oracle (the geodesic way to
    /// the goal), oracle-frontier (the reachable frontier geodesically nearest the goal),
    /// oracle-rooms (the frontier most likely to lead to the goal by the room types seen),
    /// oracle-map and oracle-map-best (GLaM Nav's choice with the truth for the predicted map).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "glam")]
    agent: Vec<AgentKind>,
    #[arg(long, default_value = "models/glam-tiny")]
    model: PathBuf,
    /// An episode set (`glam sim episodes`); without one, --count episodes of --split.
    #[arg(long)]
    episodes: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "val")]
    split: Split,
    /// Homes of the generated episodes (an episode file names its own).
    #[arg(long, value_enum, default_value = "easy")]
    homes: Homes,
    #[arg(long, default_value_t = 4)]
    count: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Episodes run at once (default: one per core).
    #[arg(long)]
    workers: Option<usize>,
    #[arg(long, default_value = "runs/eval")]
    out: PathBuf,
    /// Pictures (path and memory) of the first this many episodes of each agent (of the whole
    /// run's episodes, under --shard too).
    #[arg(long, default_value_t = 2)]
    pictures: usize,
    #[arg(long, value_enum, env = "GLAM_BACKEND", default_value = "auto")]
    backend: BackendChoice,
    /// The visual features: synthetic (the simulator's, of the episode's scene), or a
    /// vision-language encoder run on the frames' RGB, siglip:DIR (SigLIP, SigLIP 2) or
    /// clip:DIR, a Hugging Face model directory.
    #[arg(long, value_parser = FeatureSource::parse, default_value = "synthetic")]
    features: FeatureSource,
    /// Continue an interrupted run in --out: the episodes each agent's `progress.jsonl` holds
    /// are not run again (same episodes, agents and model as the first run).
    #[arg(long)]
    resume: bool,
    /// This machine's part of the episodes, "i/n" (0-based): the i-th of n contiguous runs, as
    /// a Slurm array task runs it (scripts/slurm_array.sh); `--merge` joins the parts.
    #[arg(long, value_parser = super::parse_part, conflicts_with = "merge")]
    shard: Option<(usize, usize)>,
    /// Join finished runs of parts of these episodes (the --out folders of `--shard` runs, or
    /// of a cluster's chunks) into --out, as one run on one machine writes it; nothing is run
    /// again, and an episode in none of the parts is an error.
    #[arg(long, num_args = 1..)]
    merge: Vec<PathBuf>,
    /// Write each episode's steps (pose, action, mode, target, and what the simulator knows:
    /// distance to the goal, success place, goal in sight) to OUT/AGENT/trace/EPISODE.jsonl.
    #[arg(long)]
    trace: bool,
    #[command(flatten)]
    tuning: Tuning,
}

/// Settings of the agents that a run changes from their defaults (`nav::AgentConfig`).
#[derive(clap::Args, Clone, Copy, Debug, Default)]
pub struct Tuning {
    /// Map tokens into GLaM's history every this many steps.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    history_every: Option<u32>,
    /// GLaM Nav's choice (docs/nav.md): a retrieved candidate scores its retrieval score plus
    /// this.
    #[arg(long, value_parser = finite, allow_hyphen_values = true)]
    candidate_margin: Option<f32>,
    /// GLaM Nav's choice: a frontier's score less this per metre from the last predicted
    /// waypoint.
    #[arg(long, value_parser = per_metre)]
    waypoint_weight: Option<f32>,
    /// GLaM Nav's choice: every score less this per metre of path.
    #[arg(long, value_parser = per_metre)]
    path_weight: Option<f32>,
    /// GLaM Nav's choice: another option must beat the subgoal chosen last by this to replace
    /// it.
    #[arg(long, value_parser = non_negative)]
    switch_margin: Option<f32>,
    /// How far from a frontier's target (m) what going there reveals is taken (`oracle-map`).
    #[arg(long, value_parser = metres)]
    query_radius: Option<f32>,
    /// In choosing the revealed voxel most like the goal (`oracle-map-best`): what a voxel's
    /// match loses per metre from the frontier's target.
    #[arg(long, value_parser = per_metre)]
    query_decay: Option<f32>,
    /// GLaM Nav's choice: asked at the places of a lattice of this many metres within
    /// --place-reach of the frontiers' targets, each frontier owning those within reach.
    #[arg(long, value_parser = metres)]
    place_spacing: Option<f32>,
    /// Metres from a frontier's target within which the lattice's places are its (8).
    #[arg(long, value_parser = metres)]
    place_reach: Option<f32>,
    /// GLaM Nav's choice: a place's score less this per metre from the frontier's target.
    #[arg(long, value_parser = per_metre)]
    place_weight: Option<f32>,
    /// GLaM Nav's choice: a place's feature scores its cosine with the goal's text, or its dot
    /// product with the goal's unit text feature, 0 where there is nothing to reveal.
    #[arg(long, value_enum)]
    place_score: Option<PlaceScore>,
}

/// `s` as a finite number >= 0, or an error saying it should be `what`.
fn at_least_zero(s: &str, what: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("{s:?}: expected {what}")),
    }
}

/// A weight per metre: finite and not negative.
pub(super) fn per_metre(s: &str) -> Result<f32, String> {
    at_least_zero(s, "a finite weight >= 0 per metre")
}

/// A margin: finite and not negative.
fn non_negative(s: &str) -> Result<f32, String> {
    at_least_zero(s, "a finite number >= 0")
}

/// A finite number.
fn finite(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("{s:?}: expected a finite number")),
    }
}

/// A distance: finite and positive.
pub(super) fn metres(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?}: expected a finite distance > 0 in metres")),
    }
}

impl Tuning {
    fn apply(&self, c: &mut AgentConfig) {
        if let Some(v) = self.history_every {
            c.history_every = v;
        }
        if let Some(v) = self.candidate_margin {
            c.candidate_margin = v;
        }
        if let Some(v) = self.waypoint_weight {
            c.waypoint_weight = v;
        }
        if let Some(v) = self.path_weight {
            c.path_weight = v;
        }
        if let Some(v) = self.switch_margin {
            c.switch_margin = v;
        }
        if let Some(v) = self.query_radius {
            c.query_radius = v;
        }
        if let Some(v) = self.query_decay {
            c.query_decay = v;
        }
        if let Some(v) = self.place_spacing {
            c.place_spacing = v;
        }
        if let Some(v) = self.place_reach {
            c.place_reach = v;
        }
        if let Some(v) = self.place_weight {
            c.place_weight = v;
        }
        if let Some(v) = self.place_score {
            c.place_score = v;
        }
    }
}

/// The agent `kind` for the episode `sim` was just reset to, with `tuning`'s settings and the
/// command's feature service: its encoder, or the synthetic features of the episode's scene.
pub(crate) fn make_agent(
    kind: AgentKind,
    loaded: &Loaded,
    config: &SimConfig,
    sim: &Simulator,
    tuning: &Tuning,
) -> Result<NavAgent, NavError> {
    let glam = &loaded.glam;
    let service = match &loaded.encoder {
        Some(encoder) => encoder.service(),
        None => {
            let (d_f, ..) = memory_sizes(glam.as_deref());
            let mut service = SyntheticFeatures::new(d_f, 1);
            if let Some(scene) = sim.scene() {
                service.set_scene(scene);
            }
            Box::new(service)
        }
    };
    let mut agent = build_agent(
        kind,
        glam,
        service,
        config.rig.max_depth,
        Some(sim),
        loaded.fusion.clone(),
    )?;
    tuning.apply(&mut agent.config);
    Ok(agent)
}

/// What the agents of a command run with: the model when one of them needs it, on the chosen
/// backend, and under `--backend gpu` the GPU their memories fuse on.
pub(crate) struct Loaded {
    pub glam: Option<Arc<Glam>>,
    pub fusion: Option<Arc<crate::backend::gpu::Gpu>>,
    /// The encoder of `--features`, where one is chosen.
    pub encoder: Option<SharedEncoder>,
    backend: Option<super::Selected>,
}

impl Loaded {
    /// No model and no GPU (the expert, the baselines on the CPU).
    pub fn nothing() -> Self {
        Self {
            glam: None,
            fusion: None,
            encoder: None,
            backend: None,
        }
    }

    /// With `--profile`, the GPU time per op of everything the command ran there.
    pub fn report(&self) {
        if let Some(b) = &self.backend {
            b.report();
        }
    }
}

/// The model, loaded onto the chosen backend, when one of `kinds` needs it; the GPU for the
/// memories' fusion when the backend is `gpu` (under `auto` the memories stay on the CPU: a
/// failure there could not fall back).
pub(crate) fn load_model(
    kinds: &[AgentKind],
    model: &std::path::Path,
    choice: BackendChoice,
    features: &FeatureSource,
) -> Result<Loaded, Box<dyn Error>> {
    let oracle_map = [AgentKind::OracleMap, AgentKind::OracleMapBest];
    if let Some(k) = kinds.iter().find(|k| oracle_map.contains(k)) {
        if *features != FeatureSource::Synthetic {
            return Err(format!(
                "agent {k} takes the simulator's synthetic features (its truth is the scene's, \
                 fused from them): not --features {features}"
            )
            .into());
        }
    }
    let needs = kinds.iter().any(|k| k.needs_model());
    if !needs && !matches!(choice, BackendChoice::Gpu) && *features == FeatureSource::Synthetic {
        return Ok(Loaded::nothing());
    }
    let backend = super::select_backend(choice)?;
    let glam = if needs {
        let mut g = Glam::load(model)?;
        backend.place(&mut g, choice);
        Some(Arc::new(g))
    } else {
        None
    };
    let fusion = match (&backend, choice) {
        (super::Selected::Gpu(g), BackendChoice::Gpu) => Some(g.clone()),
        _ => None,
    };
    let encoder = super::features::load(features, &backend)?;
    if let (Some(e), Some(g)) = (&encoder, &glam) {
        if e.config().embed_dim != g.config.d_f {
            return Err(format!(
                "--features gives D_f = {}, but {} takes D_f = {} (a model trained on these \
                 features is needed; the baselines take any D_f)",
                e.config().embed_dim,
                model.display(),
                g.config.d_f
            )
            .into());
        }
    }
    Ok(Loaded {
        glam,
        fusion,
        encoder,
        backend: Some(backend),
    })
}

pub fn run_cmd(args: Args) -> Result<(), Box<dyn Error>> {
    let kinds = &args.agent;
    let loaded = load_model(kinds, &args.model, args.backend, &args.features)?;
    let episodes = match &args.episodes {
        Some(path) => EpisodeSet::load(path)?.episodes,
        None => generate(
            args.split,
            args.homes,
            args.count,
            args.seed,
            SimConfig::default().rig.camera_height,
        ),
    };
    // Pictures of the first episodes of the whole run, whichever part runs them.
    let first: Vec<String> = episodes
        .iter()
        .take(args.pictures)
        .map(|e| e.id.clone())
        .collect();
    let episodes = match args.shard {
        Some((i, n)) => crate::data::part(&episodes, i, n).to_vec(),
        None => episodes,
    };
    let workers = args
        .workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let config = SimConfig::default();
    let mut all = vec![];
    for &kind in kinds {
        let dir = args.out.join(kind.name());
        std::fs::create_dir_all(&dir)?;
        // The settings the agent ran with, beside its results; a resumed run keeps them.
        let mut settings = AgentConfig::default();
        args.tuning.apply(&mut settings);
        let text = serde_json::to_string_pretty(&settings)? + "\n";
        let settings_path = dir.join("settings.json");
        if args.resume && settings_path.exists() {
            same_settings(&settings_path, &settings, "--resume")?;
        }
        let merging = !args.merge.is_empty();
        if merging {
            let parts: Vec<PathBuf> = args.merge.iter().map(|p| p.join(kind.name())).collect();
            for part in &parts {
                same_settings(&part.join("settings.json"), &settings, "--merge")?;
            }
            ProgressLog::merge(&dir, &parts, &episodes)?;
            copy_pictures(&parts, &dir)?;
        }
        std::fs::write(&settings_path, text)?;
        let (log, done) = ProgressLog::open(&dir, &episodes, args.resume || merging)?;
        let todo: Vec<_> = episodes
            .iter()
            .filter(|e| !done.contains_key(&e.id))
            .cloned()
            .collect();
        if merging && !todo.is_empty() {
            return Err(format!(
                "--merge: {} of the {} episodes are in none of the parts' {} folders (the first: {})",
                todo.len(),
                episodes.len(),
                kind.name(),
                todo[0].id
            )
            .into());
        }
        let make = |sim: &Simulator| make_agent(kind, &loaded, &config, sim, &args.tuning);
        let bar = super::record::bar(todo.len(), kind.name());
        let successes = AtomicUsize::new(done.values().filter(|r| r.metrics.success).count());
        let resources = GpuResources::new(loaded.glam.as_deref().and_then(Glam::gpu), &dir)?;
        let progress = |r: &crate::eval::EpisodeResult| {
            log.append(r)?;
            let won = successes.fetch_add(usize::from(r.metrics.success), Ordering::Relaxed)
                + usize::from(r.metrics.success);
            bar.inc(1);
            resources.sample(bar.position());
            bar.set_message(format!(
                "{won} succeeded, last {} ({:.1} ms/step)",
                r.metrics.episode, r.metrics.ms_per_step
            ));
            Ok(())
        };
        let keep = |ep: &crate::sim::Episode, agent: &NavAgent, sim: &Simulator| {
            let (Some(scene), Some(grid), Some(goal)) = (sim.scene(), sim.grid(), sim.goal())
            else {
                return;
            };
            if !first.contains(&ep.id) {
                return;
            }
            let top = dir.join(format!("{}.png", ep.id));
            let marks = &agent.subgoals;
            if let Err(e) = episode_png(
                &top,
                scene,
                grid,
                Some((goal, &ep.goal_instances)),
                sim.path(),
                marks,
                60.0,
            ) {
                eprintln!("warning: {e}");
            }
            if let Err(e) = agent.memory.render(
                &dir.join(format!("{}_memory.png", ep.id)),
                50.0,
                Some(agent.config.grid.body),
            ) {
                eprintln!("warning: {e}");
            }
        };
        let trace = args.trace.then(|| dir.join("trace"));
        if let Some(t) = &trace {
            std::fs::create_dir_all(t)?;
        }
        let mut ran = run(
            &make,
            &todo,
            config,
            workers,
            &progress,
            &keep,
            trace.as_deref(),
        )?
        .into_iter();
        bar.finish_and_clear();
        // In episode order: what the earlier run finished, and what this one ran.
        let results: Vec<_> = episodes
            .iter()
            .map(|e| match done.get(&e.id) {
                Some(r) => r.clone(),
                None => ran.next().expect("one result per episode run"),
            })
            .collect();
        resources.finish()?;
        let summary = write(&dir, kind.name(), &results)?;
        all.push((kind.name(), summary, results));
    }
    let mut table = String::new();
    for (i, (_, s, _)) in all.iter().enumerate() {
        if i == 0 {
            table = s.table();
        } else {
            table += &format!("\n{}", s.row());
        }
    }
    println!("{table}");
    let pairs: Vec<_> = all
        .iter()
        .skip(1)
        .map(|(k, _, r)| paired(all[0].0, &all[0].2, k, r))
        .collect();
    if !pairs.is_empty() {
        println!("\n{}", Paired::table(&pairs));
    }
    if !pairs.is_empty() {
        std::fs::write(
            args.out.join("paired.json"),
            serde_json::to_string_pretty(&pairs)? + "\n",
        )?;
    }
    println!("results and pictures in {}", args.out.display());
    loaded.report();
    Ok(())
}

/// Checks that the run whose settings are in `path` had `ours` (`why`: the option that needs
/// it). Compared as values: a setting added since the run was made reads as its default, which
/// is what the run had.
fn same_settings(
    path: &std::path::Path,
    ours: &AgentConfig,
    why: &str,
) -> Result<(), Box<dyn Error>> {
    let before = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let theirs: AgentConfig =
        serde_json::from_str(&before).map_err(|e| format!("{}: {e}", path.display()))?;
    if &theirs != ours {
        let ours = serde_json::to_string_pretty(ours)?;
        return Err(format!(
            "{}: {why} with other settings than the run's (theirs:\n{before}ours:\n{ours}\n)",
            path.display()
        )
        .into());
    }
    Ok(())
}

/// The parts' pictures (the first episodes', where a part ran them), into `dir`.
fn copy_pictures(parts: &[PathBuf], dir: &std::path::Path) -> Result<(), Box<dyn Error>> {
    for part in parts {
        for entry in std::fs::read_dir(part).map_err(|e| format!("{}: {e}", part.display()))? {
            let path = entry?.path();
            if path.extension().is_some_and(|e| e == "png") {
                if let Some(name) = path.file_name() {
                    std::fs::copy(&path, dir.join(name))
                        .map_err(|e| format!("{}: {e}", path.display()))?;
                }
            }
        }
    }
    Ok(())
}

/// What the device has made, written after each episode to `gpu_resources.csv`: in the steady
/// state the counts stop growing, which is how a long run shows its GPU buffers are bounded.
struct GpuResources<'a> {
    gpu: Option<&'a crate::backend::gpu::Gpu>,
    file: std::sync::Mutex<Option<std::io::BufWriter<std::fs::File>>>,
    failed: std::sync::Mutex<Option<std::io::Error>>,
    start: std::time::Instant,
}

impl<'a> GpuResources<'a> {
    fn new(
        gpu: Option<&'a crate::backend::gpu::Gpu>,
        dir: &std::path::Path,
    ) -> Result<Self, Box<dyn Error>> {
        let file = match gpu {
            Some(_) => {
                let path = dir.join("gpu_resources.csv");
                let mut f = std::io::BufWriter::new(std::fs::File::create(&path)?);
                writeln!(
                    f,
                    "episodes,seconds,buffers_created,bytes_created,bind_groups_created,bind_groups_cached"
                )?;
                Some(f)
            }
            None => None,
        };
        Ok(Self {
            gpu,
            file: std::sync::Mutex::new(file),
            failed: std::sync::Mutex::default(),
            start: std::time::Instant::now(),
        })
    }

    fn sample(&self, episodes: u64) {
        let mut file = self.file.lock().unwrap_or_else(|p| p.into_inner());
        let (Some(gpu), Some(f)) = (self.gpu, file.as_mut()) else {
            return;
        };
        let s = gpu.stats();
        let written = writeln!(
            f,
            "{episodes},{:.1},{},{},{},{}",
            self.start.elapsed().as_secs_f64(),
            s.buffers_created,
            s.bytes_created,
            s.bind_groups_created,
            s.bind_groups_cached
        )
        .and_then(|()| f.flush());
        if let Err(e) = written {
            let mut failed = self.failed.lock().unwrap_or_else(|p| p.into_inner());
            failed.get_or_insert(e);
        }
    }

    fn finish(&self) -> Result<(), Box<dyn Error>> {
        if let Some(e) = self.failed.lock().unwrap_or_else(|p| p.into_inner()).take() {
            return Err(format!("writing gpu_resources.csv: {e}").into());
        }
        if let Some(gpu) = self.gpu {
            eprintln!("GPU: {}", gpu.stats());
        }
        Ok(())
    }
}
