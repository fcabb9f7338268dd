//! `glam bench`: latency of one prediction (a context prefill of T tokens, then Q query reads)
//! on the CPU or the GPU, p50/p90/p99 over repeated runs after warm-up.

use std::error::Error;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use crate::model::{Backbone, BackboneConfig, Weights};
use crate::tensor::random::uniform;
use crate::tensor::WeightDtype;

use super::backend::{BackendChoice, Selected};
use super::progress::percentile;

#[derive(clap::Args)]
pub struct Args {
    /// A model directory (its weights), or use --config with --random-weights.
    #[arg(long, conflicts_with = "config")]
    model: Option<PathBuf>,
    /// A backbone config.json, for a benchmark at real sizes with random weights.
    #[arg(long, requires = "random_weights")]
    config: Option<PathBuf>,
    /// A vision-language encoder's config.json (SigLIP, SigLIP 2, CLIP): time its feature step,
    /// --images views through the vision tower, with random weights.
    #[arg(long, requires = "random_weights", conflicts_with_all = ["model", "config"])]
    encoder: Option<PathBuf>,
    /// Views per encoder step.
    #[arg(long, default_value_t = 4, requires = "encoder")]
    images: usize,
    #[arg(long)]
    random_weights: bool,
    /// Context tokens per prediction.
    #[arg(long, default_value_t = 1024)]
    tokens: usize,
    /// Queries read per prediction.
    #[arg(long, default_value_t = 64)]
    queries: usize,
    #[arg(long, default_value_t = 10)]
    runs: usize,
    #[arg(long, default_value_t = 2)]
    warmup: usize,
    #[arg(long, value_enum, env = "GLAM_BACKEND", default_value = "auto")]
    backend: BackendChoice,
    /// Also write the figures as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Time the GPU's GEMM kernels alone at the --config's MLP shapes, with M = --tokens.
    #[arg(long, requires = "config")]
    gemm: bool,
}

pub fn run(args: Args) -> Result<(), Box<dyn Error>> {
    if args.runs == 0 || args.tokens == 0 || args.queries == 0 {
        return Err("--runs, --tokens and --queries must be at least 1".into());
    }
    if let (true, Some(config)) = (args.gemm, &args.config) {
        return super::bench_gemm::run(config, args.tokens, args.runs, args.json.as_deref());
    }
    let backend = super::backend::select_backend(args.backend)?;
    if let Some(config) = &args.encoder {
        if args.images == 0 {
            return Err("--images must be at least 1".into());
        }
        let settings = super::bench_encoder::Settings {
            config,
            images: args.images,
            runs: args.runs,
            warmup: args.warmup,
            json: args.json.as_deref(),
        };
        return super::bench_encoder::run(settings, backend);
    }
    let (backbone, source) = match (&args.model, &args.config) {
        (Some(dir), _) => (Backbone::load(dir)?, dir.display().to_string()),
        (None, Some(cfg)) => {
            let config = BackboneConfig::from_file(cfg)?;
            eprintln!("building {} with random f32 weights ...", cfg.display());
            (
                Backbone::new(config, &Weights::random(7, WeightDtype::F32))?,
                format!("{} (random weights)", cfg.display()),
            )
        }
        (None, None) => return Err("give --model DIR, or --config FILE --random-weights".into()),
    };
    let backbone = Arc::new(super::backend::at_precision(backbone));
    let h = backbone.config.hidden_size;
    let (t, q) = (args.tokens, args.queries);
    let ctx_embeds = uniform(1, "context", t * h, 1.0);
    let q_embeds = uniform(2, "queries", q * h, 1.0);
    let row = |n: usize, seed: u64| -> Vec<i64> {
        uniform(seed, "positions", n, 1.0)
            .iter()
            .map(|u| (u * 64.0) as i64 + 64)
            .collect()
    };
    let ctx_pos = [row(t, 3), row(t, 4), row(t, 5)];
    let q_pos = [row(q, 6), row(q, 7), row(q, 8)];
    let gpu = match &backend {
        Selected::Gpu(g) => Some(backbone.on(g.clone())),
        Selected::Cpu => None,
    };
    let one = || -> Result<(f64, f64), Box<dyn Error>> {
        let start = Instant::now();
        let out = match &gpu {
            Some(g) => {
                let cache = g.prefill(&ctx_embeds, [&ctx_pos[0], &ctx_pos[1], &ctx_pos[2]])?;
                g.backend().sync()?;
                let prefill = start.elapsed().as_secs_f64();
                (
                    prefill,
                    g.read(&cache, &q_embeds, [&q_pos[0], &q_pos[1], &q_pos[2]])?,
                )
            }
            None => {
                let cache =
                    backbone.prefill(&ctx_embeds, [&ctx_pos[0], &ctx_pos[1], &ctx_pos[2]])?;
                let prefill = start.elapsed().as_secs_f64();
                (
                    prefill,
                    backbone.read(&cache, &q_embeds, [&q_pos[0], &q_pos[1], &q_pos[2]])?,
                )
            }
        };
        if !out.1.iter().all(|v| v.is_finite()) {
            return Err("non-finite output".into());
        }
        Ok((start.elapsed().as_secs_f64(), out.0))
    };
    for i in 0..args.warmup {
        let (s, _) = one()?;
        eprintln!("  warm-up {i}: {:.1} ms", s * 1e3);
    }
    let stats = || gpu.as_ref().map(|g| g.backend().stats());
    let before = stats();
    let (mut total, mut prefill) = (Vec::new(), Vec::new());
    for i in 0..args.runs {
        let (s, p) = one()?;
        eprintln!("  run {i}: {:.1} ms", s * 1e3);
        total.push(s);
        prefill.push(p);
    }
    // What the timed runs made on the device: zero in the steady state.
    let made = before.zip(stats()).map(|(b, a)| {
        (
            a.buffers_created - b.buffers_created,
            a.bind_groups_created - b.bind_groups_created,
        )
    });
    total.sort_by(f64::total_cmp);
    prefill.sort_by(f64::total_cmp);
    let (p50, p90, p99) = (
        percentile(&total, 0.5),
        percentile(&total, 0.9),
        percentile(&total, 0.99),
    );
    let device = gpu.as_ref().map_or(
        format!(
            "cpu, {} threads, {}",
            rayon::current_num_threads(),
            backbone.backend().precision().name()
        ),
        |g| format!("gpu: {}", g.backend().adapter.name),
    );
    println!(
        "| backbone | device | T | Q | runs | p50 | p90 | p99 | prefill p50 | tokens/s at p50 |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    println!(
        "| {source} | {device} | {t} | {q} | {} | {:.1} ms | {:.1} ms | {:.1} ms | {:.1} ms | {:.0} |",
        args.runs,
        p50 * 1e3,
        p90 * 1e3,
        p99 * 1e3,
        percentile(&prefill, 0.5) * 1e3,
        (t + q) as f64 / p50
    );
    if let Some((buffers, groups)) = made {
        println!("GPU objects made during the timed runs: {buffers} buffers, {groups} bind groups");
    }
    if let Some(path) = &args.json {
        let json = serde_json::json!({
            "backbone": source, "device": device, "tokens": t, "queries": q, "runs": args.runs,
            "p50_ms": p50 * 1e3, "p90_ms": p90 * 1e3, "p99_ms": p99 * 1e3,
            "prefill_p50_ms": percentile(&prefill, 0.5) * 1e3, "tokens_per_s": (t + q) as f64 / p50,
            "gpu_buffers_created_in_runs": made.map(|m| m.0),
            "gpu_bind_groups_created_in_runs": made.map(|m| m.1),
        });
        std::fs::write(path, format!("{json:#}\n"))?;
    }
    backend.report();
    Ok(())
}
