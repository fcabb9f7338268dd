//! The `glam` command: one file per subcommand, thin over the library.

mod backbone;
mod bench;
mod devices;
mod predict;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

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
}

/// Where a command computes.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum BackendChoice {
    Cpu,
    Gpu,
    /// The GPU when one is usable, else the CPU.
    Auto,
}

/// The backend a command runs on, as chosen.
pub(crate) enum Selected {
    Cpu,
    Gpu(std::sync::Arc<crate::backend::gpu::Gpu>),
}

/// `cpu`; `gpu` (any adapter, software ones included); or `auto`: a hardware adapter if there is
/// one, else the CPU. Says which in one line on stderr.
fn select_backend(choice: BackendChoice) -> Result<Selected, Box<dyn std::error::Error>> {
    use crate::backend::gpu::Gpu;
    let gpu = |g: Gpu| {
        eprintln!(
            "backend: gpu ({}, {}, {})",
            g.adapter.name, g.adapter.backend, g.adapter.device_type
        );
        Selected::Gpu(std::sync::Arc::new(g))
    };
    match choice {
        BackendChoice::Cpu => {
            eprintln!("backend: cpu ({} threads)", rayon::current_num_threads());
            Ok(Selected::Cpu)
        }
        BackendChoice::Gpu => Ok(gpu(
            Gpu::new(true).map_err(|e| format!("--backend gpu: {e}"))?
        )),
        BackendChoice::Auto => match Gpu::new(false) {
            Ok(g) => Ok(gpu(g)),
            Err(e) => {
                eprintln!(
                    "backend: cpu ({e}; {} threads)",
                    rayon::current_num_threads()
                );
                Ok(Selected::Cpu)
            }
        },
    }
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Some(n) = cli.threads {
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
        {
            eprintln!("error: --threads {n}: {e}");
            return ExitCode::FAILURE;
        }
    }
    let result = match cli.command {
        Command::Backbone(args) => backbone::run(args),
        Command::Predict(args) => predict::run(args),
        Command::Devices => devices::run(),
        Command::Bench(args) => bench::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
