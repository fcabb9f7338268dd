//! The `glam` command: one file per subcommand, thin over the library.

mod backbone;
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
}

/// Where a command computes.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum BackendChoice {
    Cpu,
    Gpu,
    /// The GPU when one is usable, else the CPU.
    Auto,
}

/// The backend a command runs on; only the CPU path exists in this build.
fn select_backend(choice: BackendChoice) -> Result<(), Box<dyn std::error::Error>> {
    match choice {
        BackendChoice::Cpu | BackendChoice::Auto => Ok(()),
        BackendChoice::Gpu => Err(
            "--backend gpu: this build has no GPU backend yet; use --backend cpu or auto".into(),
        ),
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
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
