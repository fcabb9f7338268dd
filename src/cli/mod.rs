//! The `glam` command: one file per subcommand, thin over the library.

mod ask;
mod backbone;
mod bench;
mod bench_encoder;
mod bench_gemm;
mod compare;
mod demo;
mod devices;
mod eval;
mod features;
mod memory;
mod predict;
mod record;
mod score;
mod sim;
mod tokens;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::backend::cpu::Precision;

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

static PROFILE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
/// `--precision`, set once before the command runs.
static PRECISION: std::sync::OnceLock<Precision> = std::sync::OnceLock::new();

pub(crate) fn precision() -> Precision {
    PRECISION.get().copied().unwrap_or_default()
}

/// A backbone loaded for the CPU, at `--precision`.
pub(crate) fn at_precision(model: crate::model::Backbone) -> crate::model::Backbone {
    match precision() {
        Precision::F32 => model,
        p => model.at_precision(p),
    }
}

impl Selected {
    /// Puts `glam` on the selected GPU. Under `auto` a failure of the GPU later is recorded on
    /// stderr and the model goes on on the CPU.
    pub(crate) fn place(&self, glam: &mut crate::model::Glam, choice: BackendChoice) {
        if precision() != Precision::F32 {
            glam.set_precision(precision());
        }
        if let Selected::Gpu(g) = self {
            glam.use_gpu(g.clone());
            if matches!(choice, BackendChoice::Auto) {
                glam.fall_back_to_cpu();
            }
        }
    }

    /// With `--profile`, the table of GPU time per op, most expensive first.
    pub(crate) fn report(&self) {
        if !PROFILE.load(std::sync::atomic::Ordering::Relaxed) {
            return;
        }
        let Selected::Gpu(g) = self else {
            return eprintln!("--profile: nothing to report on the CPU backend (it times GPU ops)");
        };
        let (rows, unmeasured) = g.profile();
        let total: f64 = rows.iter().map(|r| r.total_ms).sum();
        println!("\n| op | GPU time | share | dispatches | per dispatch |\n|---|---|---|---|---|");
        for r in &rows {
            println!(
                "| {} | {:.3} ms | {:.1}% | {} | {:.1} us |",
                r.op,
                r.total_ms,
                100.0 * r.total_ms / total.max(f64::MIN_POSITIVE),
                r.dispatches,
                1e3 * r.total_ms / r.dispatches.max(1) as f64
            );
        }
        println!("| total | {total:.3} ms | | | |");
        if unmeasured > 0 {
            println!("({unmeasured} dispatches past the query capacity went unmeasured)");
        }
    }
}

/// `--shard i/n`: this machine's part of a command's work, 0 <= i < n.
pub(crate) fn parse_part(s: &str) -> Result<(usize, usize), String> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("{s:?}: expected i/n"))?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|e| format!("{s:?}: {e}"))?,
        n.trim().parse().map_err(|e| format!("{s:?}: {e}"))?,
    );
    if n == 0 || i >= n {
        return Err(format!("{s:?}: expected 0 <= i < n"));
    }
    Ok((i, n))
}

/// `cpu`; `gpu` (any adapter, software ones included); or `auto`: a hardware adapter if there is
/// one, else the CPU. Says which in one line on stderr.
fn select_backend(choice: BackendChoice) -> Result<Selected, Box<dyn std::error::Error>> {
    use crate::backend::gpu::Gpu;
    let gpu = |g: Gpu| -> Result<Selected, Box<dyn std::error::Error>> {
        eprintln!(
            "backend: gpu ({}, {}, {}, {} weights)",
            g.adapter.name,
            g.adapter.backend,
            g.adapter.device_type,
            if g.f16_weights() { "f16" } else { "f32" }
        );
        if PROFILE.load(std::sync::atomic::Ordering::Relaxed) {
            g.enable_profiling()?;
        }
        Ok(Selected::Gpu(std::sync::Arc::new(g)))
    };
    let cpu = |why: String| {
        let products = match precision() {
            Precision::F32 => "",
            Precision::Bf16 => ", bf16 products on the f32 GEMM",
        };
        eprintln!(
            "backend: cpu ({why}{} threads{products})",
            rayon::current_num_threads()
        );
        Ok(Selected::Cpu)
    };
    match (choice, precision()) {
        (BackendChoice::Cpu, _) => cpu(String::new()),
        (BackendChoice::Gpu, Precision::Bf16) => {
            Err("--precision bf16 is a CPU path: use --backend cpu (the GPU computes in f32, with f16 or f32 weights)".into())
        }
        (BackendChoice::Auto, Precision::Bf16) => cpu("--precision bf16; ".into()),
        (BackendChoice::Gpu, _) => gpu(Gpu::new(true).map_err(|e| format!("--backend gpu: {e}"))?),
        (BackendChoice::Auto, _) => match Gpu::new(false) {
            Ok(g) => gpu(g),
            Err(e) => cpu(format!("{e}; ")),
        },
    }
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
    PROFILE.store(cli.profile, std::sync::atomic::Ordering::Relaxed);
    // Once per process: a process that runs commands again (a cluster's worker) keeps the first
    // command's precision and threads, and a later command asking for others is refused.
    if *PRECISION.get_or_init(|| cli.precision) != cli.precision {
        return Err(format!(
            "--precision {:?}: this process runs at {:?} (set by its first command)",
            cli.precision,
            precision()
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
