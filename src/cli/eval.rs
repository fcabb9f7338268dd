//! `glam eval`: agents on the same simulator episodes, with the metrics table, per-episode
//! results, summaries with intervals, paired comparisons and pictures.

use std::error::Error;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::agents::{load_model, make_agent, Tuning};
use super::backend::BackendChoice;
use crate::eval::{paired, run, write, Paired, ProgressLog};
use crate::model::{FeatureSource, Glam};
use crate::nav::{AgentConfig, AgentKind, NavAgent};
use crate::sim::{episode_png, generate, EpisodeSet, Homes, SimConfig, Simulator, Split};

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
    #[arg(long, value_parser = super::parse::parse_part, conflicts_with = "merge")]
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
        args.tuning.apply(&mut settings)?;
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
        let bar = super::progress::bar(todo.len(), kind.name());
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
