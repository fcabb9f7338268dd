//! `glam demo`: the agent explores to a goal, is asked where an object it saw on the way is,
//! and goes back to it from its saved memory.

use std::error::Error;
use std::path::PathBuf;

use super::agents::{load_model, make_agent};
use super::backend::BackendChoice;
use crate::eval::return_demo;
use crate::model::FeatureSource;
use crate::nav::AgentKind;
use crate::sim::{generate, EpisodeSet, Homes, SimConfig, Simulator, Split, Summary};

#[derive(clap::Args)]
pub struct Args {
    /// The agent (as `glam eval --agent` names them).
    #[arg(long, value_enum, default_value = "glam")]
    agent: AgentKind,
    #[arg(long, default_value = "models/glam-tiny")]
    model: PathBuf,
    /// An episode set; without one, val episodes of --seed.
    #[arg(long)]
    episodes: Option<PathBuf>,
    /// The first episode to try; later ones are tried until one sees another goal object.
    #[arg(long, default_value_t = 0)]
    episode: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long, default_value = "runs/demo")]
    out: PathBuf,
    #[arg(long, value_enum, env = "GLAM_BACKEND", default_value = "auto")]
    backend: BackendChoice,
    /// The visual features, as `glam eval --features` takes them.
    #[arg(long, value_parser = FeatureSource::parse, default_value = "synthetic")]
    features: FeatureSource,
}

pub fn run(args: Args) -> Result<(), Box<dyn Error>> {
    let loaded = load_model(&[args.agent], &args.model, args.backend, &args.features)?;
    let episodes = match &args.episodes {
        Some(p) => EpisodeSet::load(p)?.episodes,
        None => generate(Split::Val, Homes::Easy, args.episode + 8, args.seed, 0.88),
    };
    std::fs::create_dir_all(&args.out)?;
    let config = SimConfig::default();
    let make = |sim: &Simulator| make_agent(args.agent, &loaded, &config, sim, &Default::default());
    let file = args.out.join("memory.bin");
    let mut last = None;
    for ep in episodes.iter().skip(args.episode) {
        match return_demo(&make, ep, config, &file) {
            Ok(d) => {
                println!("1. {} looked for a {}:", ep.id, ep.goal);
                println!(
                    "{}",
                    Summary::of(args.agent.name(), std::slice::from_ref(&d.first)).table()
                );
                println!(
                    "2. memory saved to {}; asked {:?}",
                    file.display(),
                    d.question
                );
                println!("   {}", d.answer);
                println!("3. back to the {} from the saved memory:", d.back.goal);
                println!(
                    "{}",
                    Summary::of(args.agent.name(), std::slice::from_ref(&d.back_metrics)).table()
                );
                return Ok(());
            }
            Err(e) => {
                eprintln!("{}: {e}; trying the next episode", ep.id);
                last = Some(e);
            }
        }
    }
    Err(last.map_or_else(|| "no episodes".into(), |e| e.into()))
}
