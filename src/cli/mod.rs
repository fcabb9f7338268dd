//! The `glam` command: one file per subcommand, thin over the library.

mod agents;
mod ask;
mod backbone;
mod backend;
mod bench;
mod bench_encoder;
mod bench_gemm;
mod compare;
mod demo;
mod devices;
mod eval;
mod features;
mod memory;
mod parse;
mod predict;
mod progress;
mod record;
mod score;
mod sim;
mod tokens;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::backend::cpu::Precision;

pub use backend::BackendChoice;

#[derive(Parser)]
#[command(
    name = "glam",
    version,
    about = "GLaM engine: goal-conditioned latent world model inference"
)]
struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    /// Print GPU time per op (timestamp queries), sorted by cost, when running on the GPU.
    #[arg(long, global = true)]
    profile: bool,
    /// How the CPU's linear layers multiply: f32 (the reference), or bf16 activations by bf16
    /// weights with f32 accumulation. bf16 is a CPU path: `auto` then picks the CPU.
    #[arg(
        long,
        global = true,
        value_enum,
        env = "GLAM_PRECISION",
        default_value = "f32"
    )]
    precision: Precision,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a Qwen3 / Qwen3.5 backbone on a batch of tokens.
    Backbone(backbone::Args),
    /// Predict future map features and waypoints with GLaM for a batch of samples.
    Predict(predict::Args),
    /// List the GPU adapters of this machine with their limits and features.
    Devices,
    /// Latency of one prediction (context prefill + query reads), p50/p90/p99.
    Bench(bench::Args),
    /// Look into a saved memory: render it, summarise it.
    Memory(memory::Args),
    /// Ask a saved memory a spatial question in words.
    Ask(ask::Args),
    /// The built-in ObjectNav simulator: episode sets, the expert, pictures.
    Sim(sim::Args),
    /// Run agents (GLaM Nav, baselines, ablations) on simulator episodes and compare them.
    Eval(eval::Args),
    /// Compare finished eval runs on their shared episodes: metrics and paired statistics.
    Compare(compare::Args),
    /// Explore to a goal, answer where a seen object is, and go back to it from memory.
    Demo(demo::Args),
    /// Record episodes (the expert acting) as MCAP files, one per episode.
    Record(record::RecordArgs),
    /// Slice recordings into prediction samples (shards and a manifest).
    Slice(record::SliceArgs),
    /// Score sample shards: per-sample losses and waypoint errors, and their summary.
    Score(score::Args),
    /// Map tokens: how much of the explored map each token policy reaches.
    Tokens(tokens::Args),
}

pub fn main() -> ExitCode {
    match execute(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The `glam` command with these arguments (without the program's name), in this process: what
/// the Python bindings' `glam.cli` and so a cluster's tasks run. Help and usage errors come back
/// as errors, with clap's text.
pub fn run(args: &[String]) -> Result<(), Box<dyn std::error::Error>> {
    let cli = Cli::try_parse_from(std::iter::once("glam").chain(args.iter().map(String::as_str)))?;
    execute(cli)
}

fn execute(cli: Cli) -> Result<(), Box<dyn std::error::Error>> {
    backend::PROFILE.store(cli.profile, std::sync::atomic::Ordering::Relaxed);
    // Once per process: a process that runs commands again (a cluster's worker) keeps the first
    // command's precision and threads, and a later command asking for others is refused.
    if *backend::PRECISION.get_or_init(|| cli.precision) != cli.precision {
        return Err(format!(
            "--precision {:?}: this process runs at {:?} (set by its first command)",
            cli.precision,
            backend::precision()
        )
        .into());
    }
    if let Some(n) = cli.threads {
        if rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .is_err()
            && rayon::current_num_threads() != n
        {
            return Err(format!(
                "--threads {n}: this process's thread pool has {} (set by its first command)",
                rayon::current_num_threads()
            )
            .into());
        }
    }
    match cli.command {
        Command::Backbone(args) => backbone::run(args),
        Command::Predict(args) => predict::run(args),
        Command::Devices => devices::run(),
        Command::Bench(args) => bench::run(args),
        Command::Memory(args) => memory::run(args),
        Command::Ask(args) => ask::run(args),
        Command::Sim(args) => sim::run(args),
        Command::Eval(args) => eval::run_cmd(args),
        Command::Compare(args) => compare::run(args),
        Command::Demo(args) => demo::run(args),
        Command::Record(args) => record::record(args),
        Command::Slice(args) => record::slice_cmd(args),
        Command::Score(args) => score::run(args),
        Command::Tokens(args) => tokens::run(args),
    }
}
