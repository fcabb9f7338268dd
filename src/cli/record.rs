//! `glam record` and `glam slice`: episodes to MCAP recordings, recordings to prediction
//! samples.

use std::error::Error;
use std::path::PathBuf;

use super::progress::bar;
use rayon::prelude::*;

use crate::data::{
    merge_parts, record_episode, record_expert, slice, slice_part, DataError, QuerySampling,
    Reveal, SliceConfig,
};
use crate::model::{FeatureSource, GlamConfig, GoalTokenizer, SharedEncoder};
use crate::nav::{AgentKind, MapConfig, Revealed, QUERY_RADIUS};
use crate::sim::{EpisodeSet, SimConfig, Simulator};

#[derive(clap::Args)]
pub struct RecordArgs {
    #[arg(long)]
    episodes: PathBuf,
    /// Who acts: the simulator's shortest-path expert, or an agent as `glam eval --agent` names
    /// them (glam, glam-waypoints, glam-map, frontier, vlfm, retrieval, oracle).
    #[arg(long, default_value = "expert")]
    agent: Actor,
    #[arg(long, value_enum, env = "GLAM_BACKEND", default_value = "auto")]
    backend: super::backend::BackendChoice,
    /// The model whose sizes (D_f, token voxel) the derived map features take.
    #[arg(long, default_value = "models/glam-tiny")]
    model: PathBuf,
    /// The visual features, as `glam eval --features` takes them. With an encoder the map's D_f
    /// is the encoder's, and the recording names the encoder's directory (by its absolute path):
    /// a reader rebuilds the map by running it on the CPU.
    #[arg(long, value_parser = FeatureSource::parse, default_value = "synthetic")]
    features: FeatureSource,
    /// Label an agent's own states with the expert's walk from each (DAgger): the slicer takes
    /// its waypoints from there. Such recordings are a data set of their own.
    #[arg(long)]
    relabel: bool,
    /// Keep the recordings already in OUT and record only the episodes that have none.
    #[arg(long)]
    resume: bool,
    /// This machine's part of the episodes, "i/n" (0-based): the i-th of n contiguous runs (a
    /// Slurm array task's). Parts may share OUT: each writes only its own episodes' files.
    #[arg(long, value_parser = super::parse::parse_part)]
    shard: Option<(usize, usize)>,
    #[command(flatten)]
    tuning: super::agents::Tuning,
    #[arg(long)]
    out: PathBuf,
}

#[derive(clap::Args)]
pub struct SliceArgs {
    #[arg(long)]
    recordings: PathBuf,
    /// The model whose sizes (H, N, F, Q, D_f) and tokenizer the samples take.
    #[arg(long, default_value = "models/glam-tiny")]
    model: PathBuf,
    /// Prediction intervals in steps.
    #[arg(long, value_delimiter = ',', default_value = "1,2,4,8")]
    intervals: Vec<usize>,
    /// History steps (default: the model's H).
    #[arg(long)]
    history: Option<usize>,
    #[arg(long, default_value_t = 256)]
    shard_size: usize,
    /// One sample every this many steps (the steps that are multiples of it): neighbouring
    /// steps' samples nearly repeat, and a search's every step outgrows a training run's memory.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    stride: u64,
    /// Which future tokens become the queries: the nearest, or first those the history's last
    /// step has not seen (where the explorer asks).
    #[arg(long, value_enum, default_value_t = QuerySampling::default())]
    queries: QuerySampling,
    /// With `--queries frontier`: how far from a frontier target (m) the newly seen token
    /// voxels make its target.
    #[arg(long, default_value_t = QUERY_RADIUS)]
    query_radius: f32,
    /// With `--queries frontier`: how the voxels a frontier reveals become its target: their
    /// mean, or the one most like the goal's text.
    #[arg(long, value_enum, default_value_t = Revealed::default())]
    query_target: Revealed,
    /// With `--queries frontier`: what a revealed voxel's match to the goal loses per metre
    /// from the frontier target, in choosing the one most like the goal.
    #[arg(long, default_value_t = 0.0, value_parser = super::parse::per_metre)]
    query_decay: f32,
    /// With `--queries frontier`: the query slots are the places of a lattice of this many
    /// metres within --place-reach of the frontier targets, Q of them spread evenly from the
    /// nearest the robot to the farthest (`glam eval --place-spacing` asks about all), instead
    /// of the targets.
    #[arg(long, value_parser = super::parse::metres)]
    place_spacing: Option<f32>,
    /// Metres from a frontier target within which the lattice's places lie.
    #[arg(long, default_value_t = 8.0, value_parser = super::parse::metres)]
    place_reach: f32,
    /// With `--queries frontier`: what the last horizon step's targets are taken from: what
    /// step t + F d holds and step t does not (horizon), what the recording holds at its end
    /// (end: what the episode will have seen), or what the episode's whole scene holds (scene:
    /// what going anywhere reveals, `oracle-map`'s truth).
    #[arg(long, value_enum, default_value_t = Reveal::Horizon)]
    reveal: Reveal,
    /// With `--reveal scene`: a last-step place with nothing left to reveal gets a zero target
    /// instead of none (what `glam eval --place-score dot` scores 0).
    #[arg(long)]
    zero_where_nothing: bool,
    /// With `--queries frontier`: each frontier target scaled to unit length (what `glam eval
    /// --place-score expected` reads as something to reveal).
    #[arg(long)]
    unit_targets: bool,
    /// Write the waypoint scales s_x, s_y estimated on the training split into this model
    /// directory's glam.json (with --shard, the merge does).
    #[arg(long)]
    write_scales: Option<PathBuf>,
    /// This machine's part of the recordings, "i/n" (0-based; a Slurm array task's): its
    /// samples unpacked into the part folder OUT, for `--merge` to pack into shards.
    #[arg(long, value_parser = super::parse::parse_part, conflicts_with = "merge")]
    shard: Option<(usize, usize)>,
    /// Pack the part folders of a `--shard` run (the same recordings and options) into OUT's
    /// shards and manifest, as one machine's slice writes them.
    #[arg(long, num_args = 1..)]
    merge: Vec<PathBuf>,
    #[arg(long)]
    out: PathBuf,
}

/// Who acts in a recording.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Actor {
    Expert,
    Agent(AgentKind),
}

impl std::str::FromStr for Actor {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "expert" => Ok(Self::Expert),
            s => s
                .parse()
                .map(Self::Agent)
                .map_err(|e: crate::nav::NavError| format!("{e}, or expert")),
        }
    }
}

pub fn record(args: RecordArgs) -> Result<(), Box<dyn Error>> {
    let cfg = GlamConfig::from_file(&args.model.join("glam.json"))?;
    if args.relabel && args.agent == Actor::Expert {
        return Err("--relabel labels an agent's states with the expert's walk; the expert's own recording has it already".into());
    }
    // Long enough for the model's F waypoints at the slicer's largest default interval.
    let relabel = args.relabel.then_some(cfg.f * 8);
    let features = match &args.features {
        FeatureSource::Encoder { family, dir } => FeatureSource::Encoder {
            family: *family,
            dir: std::fs::canonicalize(dir).unwrap_or_else(|_| dir.clone()),
        },
        other => other.clone(),
    };
    let d_f = match &features {
        FeatureSource::Synthetic => cfg.d_f,
        FeatureSource::Encoder { family, dir } => {
            SharedEncoder::cached_cpu(*family, dir)?.config().embed_dim
        }
    };
    let loaded = match args.agent {
        Actor::Expert => super::agents::Loaded::nothing(),
        Actor::Agent(kind) => {
            super::agents::load_model(&[kind], &args.model, args.backend, &features)?
        }
    };
    let set = EpisodeSet::load(&args.episodes)?;
    std::fs::create_dir_all(&args.out)?;
    let sim_config = SimConfig::default();
    let map = MapConfig {
        features,
        ..MapConfig::new(d_f, cfg.token_size, sim_config.rig.max_depth)
    };
    let final_path = |id: &str| args.out.join(format!("{id}.mcap"));
    let (i, n) = args.shard.unwrap_or((0, 1));
    let todo: Vec<_> = crate::data::part(&set.episodes, i, n)
        .iter()
        .filter(|ep| !(args.resume && final_path(&ep.id).exists()))
        .collect();
    let progress = bar(todo.len(), "record");
    // One simulator per episode, episodes over the cores. A recording is written under a
    // temporary name and renamed once whole, so an interrupted run leaves no file that
    // `--resume` would take for finished.
    let done: Vec<_> = todo
        .par_iter()
        .map(|ep| -> Result<_, Box<dyn Error + Send + Sync>> {
            let mut sim = Simulator::new(sim_config);
            let path = final_path(&ep.id);
            let partial = path.with_extension("mcap.partial");
            let done = if let Actor::Agent(kind) = args.agent {
                // Made at the first step, once the recorder has reset the simulator to the
                // episode: the agent's features are those of the episode's scene.
                let mut agent = None;
                let mut act = |sim: &Simulator,
                               obs: &crate::robot::Observation|
                 -> Result<crate::robot::Action, DataError> {
                    let agent = match &mut agent {
                        Some(a) => a,
                        None => {
                            let mut a = super::agents::make_agent(
                                kind,
                                &loaded,
                                &sim.config,
                                sim,
                                &args.tuning,
                            )?;
                            crate::nav::Agent::reset(&mut a, &ep.goal)?;
                            agent.insert(a)
                        }
                    };
                    Ok(crate::nav::Agent::act(agent, obs)?)
                };
                record_episode(&mut sim, ep, &map, &partial, relabel, &mut act)?
            } else {
                record_expert(&mut sim, ep, &map, &partial)?
            };
            std::fs::rename(&partial, &path).map_err(|e| format!("{}: {e}", path.display()))?;
            progress.inc(1);
            Ok(done)
        })
        .collect::<Result<_, _>>()
        .map_err(|e| e as Box<dyn Error>)?;
    progress.finish_and_clear();
    let steps: u64 = done.iter().map(|d| u64::from(d.steps)).sum();
    let bytes: u64 = done.iter().map(|d| d.bytes).sum();
    let kept = set.episodes.len() - todo.len();
    println!(
        "recorded {} episodes ({steps} steps, {:.1} KB per step) to {}{}",
        todo.len(),
        bytes as f64 / steps.max(1) as f64 / 1e3,
        args.out.display(),
        if kept > 0 {
            format!("; {kept} were there already (--resume)")
        } else {
            String::new()
        }
    );
    Ok(())
}

/// The `.mcap` files of a folder, sorted.
pub(crate) fn recordings_in(dir: &std::path::Path) -> Result<Vec<PathBuf>, String> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    Ok(files)
}

pub fn slice_cmd(args: SliceArgs) -> Result<(), Box<dyn Error>> {
    // Only the sizes and the tokenizer: the weights play no part in slicing.
    let config = GlamConfig::from_file(&args.model.join("glam.json"))?;
    let tokenizer = GoalTokenizer::from_file(&args.model.join("tokenizer.json"))?;
    let mut cfg = SliceConfig::from_model(&config, args.intervals.clone());
    if let Some(h) = args.history {
        if h != cfg.h {
            return Err(format!("--history {h}: the model takes H = {}", cfg.h).into());
        }
    }
    cfg.shard_size = args.shard_size.max(1);
    cfg.stride = args.stride as usize;
    cfg.queries = args.queries;
    cfg.query_radius = args.query_radius;
    cfg.query_target = args.query_target;
    if args.query_decay > 0.0 && args.query_target == Revealed::Mean {
        return Err(format!(
            "--query-decay {}: chooses the voxel of --query-target best; the mean takes them all",
            args.query_decay
        )
        .into());
    }
    cfg.query_decay = args.query_decay;
    if let Some(spacing) = args.place_spacing {
        if args.queries != QuerySampling::Frontier {
            return Err(format!(
                "--place-spacing {spacing}: a lattice around frontiers is --queries frontier's"
            )
            .into());
        }
        cfg.place_spacing = spacing;
        cfg.place_reach = args.place_reach;
    }
    if args.reveal != Reveal::Horizon && args.queries != QuerySampling::Frontier {
        return Err(
            "--reveal: targets of what the episode reveals are --queries frontier's".into(),
        );
    }
    cfg.reveal = args.reveal;
    if args.zero_where_nothing && args.reveal != Reveal::Scene {
        return Err(
            "--zero-where-nothing: only the scene says where nothing is left, --reveal scene's"
                .into(),
        );
    }
    cfg.zero_where_nothing = args.zero_where_nothing;
    if args.unit_targets && args.queries != QuerySampling::Frontier {
        return Err("--unit-targets: frontier targets are --queries frontier's".into());
    }
    cfg.unit_targets = args.unit_targets;
    let files = recordings_in(&args.recordings)?;
    let progress = bar(files.len(), "slice");
    let tokenize = |text: &str| tokenizer.encode(text).map_err(DataError::from);
    let at = |i, _| progress.set_position(i as u64);
    if let Some(part) = args.shard {
        let done = slice_part(&files, part, &cfg, &tokenize, &args.out, &at)?;
        progress.finish_and_clear();
        for (p, e) in &done.failed {
            eprintln!("skipped {}: {e}", p.display());
        }
        println!(
            "part {}/{}: {} samples of {} recordings ({} could not be read) in {}; \
             `glam slice --merge` packs the parts into shards",
            part.0,
            part.1,
            done.samples,
            done.recordings,
            done.failed.len(),
            args.out.display()
        );
        return Ok(());
    }
    let outcome = if args.merge.is_empty() {
        slice(&files, &cfg, &tokenize, &args.out, &at)?
    } else {
        merge_parts(&args.merge, &files, &cfg, &config, &args.out, &at)?
    };
    progress.finish_and_clear();
    for (p, e) in &outcome.failed {
        eprintln!("skipped {}: {e}", p.display());
    }
    let stats = &outcome.splits;
    // The manifest as the paper reports it: samples per split and per interval.
    let intervals: std::collections::BTreeSet<usize> = stats
        .values()
        .flat_map(|s| s.per_interval.keys().copied())
        .collect();
    let columns: String = intervals
        .iter()
        .map(|k| format!(" interval {k} |"))
        .collect();
    println!(
        "| split | scenes | episodes | steps | samples |{columns} shards | farthest token m (p10/50/90) | query m (p10/50/90) | queries with a target | last step: query m | with a target |\n|---|---|---|---|---|{}---|---|---|---|---|---|",
        "---|".repeat(intervals.len())
    );
    for (split, s) in stats {
        let cells: String = intervals
            .iter()
            .map(|k| format!(" {} |", s.per_interval.get(k).copied().unwrap_or(0)))
            .collect();
        let q = |v: [f32; 3]| format!("{:.2} / {:.2} / {:.2}", v[0], v[1], v[2]);
        println!(
            "| {split} | {} | {} | {} | {} |{cells} {} | {} | {} | {:.3} | {} | {:.3} |",
            s.scenes,
            s.episodes,
            s.steps,
            s.samples,
            s.shards.len(),
            q(s.farthest_token_m),
            q(s.query_m),
            s.queries_with_target,
            q(s.last_step_query_m),
            s.last_step_with_target
        );
    }
    let manifest_path = args.out.join("manifest.json");
    println!(
        "manifest: {} ({} recordings could not be read)",
        manifest_path.display(),
        outcome.failed.len()
    );
    if let Some(dir) = &args.write_scales {
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&manifest_path)?)?;
        let scales = &manifest["waypoint_scales"];
        if scales.is_null() {
            return Err(
                "--write-scales: the recordings hold no training split to estimate s_x, s_y from"
                    .into(),
            );
        }
        let path = dir.join("glam.json");
        let mut cfg: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?,
        )?;
        cfg["s_x"] = scales["s_x"].clone();
        cfg["s_y"] = scales["s_y"].clone();
        std::fs::write(&path, serde_json::to_string_pretty(&cfg)? + "\n")?;
        println!(
            "wrote s_x = {}, s_y = {} into {}",
            scales["s_x"],
            scales["s_y"],
            path.display()
        );
    }
    Ok(())
}
