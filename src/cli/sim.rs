//! `glam sim`: the built-in ObjectNav simulator: make episode sets, run the expert on them, and
//! draw an episode and its views.

use std::error::Error;
use std::path::PathBuf;

use clap::Subcommand;

use crate::sim::{
    episode_png, expert_action, generate, views_png, write_results, Environment, EpisodeSet,
    SimConfig, Simulator, Split, Summary,
};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: SimCommand,
}

#[derive(Subcommand)]
enum SimCommand {
    /// Generate an episode set (JSON), reproducible from its seed.
    Episodes {
        #[arg(long, value_enum, default_value = "val")]
        split: Split,
        #[arg(long, default_value_t = 50)]
        count: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
    },
    /// Run the shortest-path expert on a set: prints the metrics and writes episodes.jsonl and
    /// summary.json into --out.
    Expert {
        #[arg(long)]
        episodes: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Draw one episode from above (with the expert's path) and its four views at a step.
    Show {
        #[arg(long)]
        episodes: PathBuf,
        /// The episode's id or its index in the set.
        #[arg(long, default_value = "0")]
        episode: String,
        /// The step (of the expert's run) whose views are drawn.
        #[arg(long, default_value_t = 0)]
        step: u32,
        #[arg(long, default_value = "sim-show")]
        out: PathBuf,
    },
}

pub fn run(args: Args) -> Result<(), Box<dyn Error>> {
    match args.command {
        SimCommand::Episodes {
            split,
            count,
            seed,
            out,
        } => {
            let set = EpisodeSet {
                split,
                seed,
                episodes: generate(split, count, seed, SimConfig::default().rig.camera_height),
            };
            set.save(&out)?;
            println!("wrote {} episodes to {}", set.episodes.len(), out.display());
        }
        SimCommand::Expert { episodes, out } => {
            let set = EpisodeSet::load(&episodes)?;
            let mut sim = Simulator::new(SimConfig {
                observe: false,
                ..SimConfig::default()
            });
            let mut results = vec![];
            for (i, ep) in set.episodes.iter().enumerate() {
                let t = std::time::Instant::now();
                let mut obs = sim.reset(ep)?;
                while !obs.done {
                    obs = sim.step(expert_action(&sim))?;
                }
                let mut m = sim.metrics();
                m.ms_per_step =
                    (t.elapsed().as_secs_f64() * 1e3 / f64::from(m.steps.max(1))) as f32;
                eprintln!(
                    "[{}/{}] {} {}: success {} spl {:.3} steps {}",
                    i + 1,
                    set.episodes.len(),
                    m.episode,
                    m.goal,
                    m.success,
                    m.spl,
                    m.steps
                );
                results.push(m);
            }
            let summary = Summary::of("expert", &results);
            println!("{}", summary.table());
            write_results(&out, &results, &summary.to_json())?;
            println!("wrote {}/episodes.jsonl and summary.json", out.display());
        }
        SimCommand::Show {
            episodes,
            episode,
            step,
            out,
        } => {
            let set = EpisodeSet::load(&episodes)?;
            let ep = set
                .episodes
                .iter()
                .find(|e| e.id == episode)
                .or_else(|| {
                    episode
                        .parse::<usize>()
                        .ok()
                        .and_then(|i| set.episodes.get(i))
                })
                .ok_or_else(|| format!("{}: no episode {episode:?}", episodes.display()))?;
            let mut sim = Simulator::new(SimConfig::default());
            std::fs::create_dir_all(&out)?;
            let mut obs = sim.reset(ep)?;
            let views = out.join(format!("views_step{step}.png"));
            loop {
                if obs.step == step {
                    views_png(&views, sim.scene().expect("reset"), &obs.frames)?;
                    println!("wrote {}", views.display());
                }
                if obs.done {
                    break;
                }
                obs = sim.step(expert_action(&sim))?;
            }
            let top = out.join("episode.png");
            let (scene, grid, goal) = (sim.scene(), sim.grid(), sim.goal());
            let (Some(scene), Some(grid), Some(goal)) = (scene, grid, goal) else {
                return Err("the episode did not start".into());
            };
            episode_png(
                &top,
                scene,
                grid,
                Some((goal, &ep.goal_instances)),
                sim.path(),
                &[],
                60.0,
            )?;
            println!("wrote {}", top.display());
            println!("{}", Summary::of("expert", &[sim.metrics()]).table());
        }
    }
    Ok(())
}
