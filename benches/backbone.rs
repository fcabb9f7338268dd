//! Backbone forward at real Qwen3.5-0.8B / Qwen3-0.6B shapes with random weights, next to this
//! machine's f32 GEMM ceiling measured in the same run.
//!
//! `cargo bench --bench backbone` (defaults: Qwen3.5-0.8B, T = 1024, f32 weights, 5 runs).
//! Environment: `GLAM_BENCH_CONFIG` (a config.json), `GLAM_BENCH_T`, `GLAM_BENCH_RUNS`,
//! `GLAM_BENCH_DTYPE` (`f32` or `bf16` weights), `GLAM_BENCH_PRECISION` (`f32` or `bf16` products),
//! `GLAM_BENCH_JSON` (write the results there).
//! Compare with `python scripts/bench_transformers.py` on the same config, T and threads.

use std::time::Instant;

// The allocator the `glam` binary uses, so the forward and the ceiling run as they do there.
#[global_allocator]
static ALLOC: glam_engine::alloc::MiMalloc = glam_engine::alloc::MiMalloc;

use glam_engine::backend::cpu::matmul::{matmul, Mat, Precision};
use glam_engine::model::{Backbone, BackboneConfig, BackboneInput, Tokens, Weights};
use glam_engine::tensor::random::uniform;
use glam_engine::tensor::{Tensor, WeightDtype};

fn env(name: &str, default: &str) -> String {
    std::env::var(name).unwrap_or_else(|_| default.to_string())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The f32 GEMM ceiling: `[m, k] x [k, n]` at the MLP's shape, median GFLOP/s of `reps`.
/// Checks a few entries against a plain dot product so the figure is of a correct product.
struct Ceiling {
    m: usize,
    n: usize,
    k: usize,
    a: Vec<f32>,
    b: Vec<f32>,
    c: Vec<f32>,
}

impl Ceiling {
    fn new(m: usize, n: usize, k: usize) -> Self {
        Self {
            m,
            n,
            k,
            a: uniform(1, "a", m * k, 1.0),
            b: uniform(2, "b", k * n, 1.0),
            c: vec![0.0; m * n],
        }
    }

    fn measure(&mut self, reps: usize) -> f64 {
        let (m, n, k) = (self.m, self.n, self.k);
        let mut times = Vec::new();
        for _ in 0..reps {
            let t = Instant::now();
            matmul(
                m,
                n,
                k,
                Mat::rows(&self.a, k),
                Mat::rows(&self.b, n),
                &mut self.c,
                n,
                false,
                true,
            );
            times.push(t.elapsed().as_secs_f64());
        }
        for &(i, j) in &[(0, 0), (m - 1, n - 1), (m / 2, n / 3)] {
            let want: f64 = (0..k)
                .map(|x| f64::from(self.a[i * k + x]) * f64::from(self.b[x * n + j]))
                .sum();
            assert!(
                (f64::from(self.c[i * n + j]) - want).abs() < 1e-3 * (k as f64).sqrt(),
                "GEMM check failed at ({i}, {j})"
            );
        }
        2.0 * (m * n * k) as f64 / median(times) / 1e9
    }
}

fn main() {
    glam_engine::alloc::keep_freed_pages();
    let config_path = env("GLAM_BENCH_CONFIG", "models/qwen3_5-0.8b/config.json");
    let seq: usize = env("GLAM_BENCH_T", "1024").parse().expect("GLAM_BENCH_T");
    let runs: usize = env("GLAM_BENCH_RUNS", "5")
        .parse()
        .expect("GLAM_BENCH_RUNS");
    let dtype = match env("GLAM_BENCH_DTYPE", "f32").as_str() {
        "bf16" => WeightDtype::BF16,
        _ => WeightDtype::F32,
    };
    let precision = match env("GLAM_BENCH_PRECISION", "f32").as_str() {
        "bf16" => Precision::Bf16,
        _ => Precision::F32,
    };
    let cfg = BackboneConfig::from_file(config_path.as_ref()).expect("config");
    let threads = rayon::current_num_threads();
    eprintln!("building {} with random {dtype:?} weights ...", config_path);
    let model = Backbone::new(cfg.clone(), &Weights::random(7, dtype)).expect("model");
    let model = match precision {
        Precision::F32 => model,
        p => model.at_precision(p),
    };
    let embeds = Tensor::new(
        &[1, seq, cfg.hidden_size],
        uniform(3, "inputs_embeds", seq * cfg.hidden_size, 1.0),
    );
    let input = BackboneInput {
        tokens: Tokens::Embeds(embeds),
        attention_mask: None,
        position_ids: None,
    };

    // Each timed forward is followed by a ceiling measurement, so that both see the same machine
    // state; the fraction is taken per run and its median reported.
    let flops = cfg.forward_flops(1, seq);
    let mut ceiling = Ceiling::new(seq, cfg.intermediate_size, cfg.hidden_size);
    let (mut times, mut ceilings, mut fractions) = (Vec::new(), Vec::new(), Vec::new());
    for r in 0..runs + 1 {
        let t = Instant::now();
        let out = model.forward(&input, false, false).expect("forward");
        let s = t.elapsed().as_secs_f64();
        assert!(
            out.last_hidden_state.data.iter().all(|v| v.is_finite()),
            "non-finite output"
        );
        let c = ceiling.measure(5);
        eprintln!(
            "  run {r}{}: forward {s:.3} s, GEMM ceiling {c:.1} GFLOP/s",
            if r == 0 { " (warm-up)" } else { "" }
        );
        if r > 0 {
            times.push(s);
            ceilings.push(c);
            fractions.push(flops / s / 1e9 / c);
        }
    }
    let fwd = median(times);
    let gflops = flops / fwd / 1e9;
    let ceiling = median(ceilings);
    let fraction = median(fractions);
    let json = serde_json::json!({
        "config": config_path, "model_type": cfg.model_type, "seq": seq, "threads": threads,
        "weights": format!("{dtype:?}"), "precision": precision.name(), "weight_bytes": model.weight_bytes(), "runs": runs,
        "forward_s_median": fwd, "tokens_per_s": seq as f64 / fwd, "forward_gflop": flops / 1e9,
        "forward_gflops": gflops, "gemm_ceiling_gflops": ceiling, "fraction_of_ceiling": fraction,
    });
    println!("| backbone | T | threads | weights | products | forward (median) | tokens/s | GFLOP/s | GEMM ceiling GFLOP/s | of ceiling |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    println!(
        "| {} | {seq} | {threads} | {dtype:?} | {} | {fwd:.2} s | {:.1} | {gflops:.1} | {ceiling:.1} | {:.0}% |",
        cfg.model_type,
        precision.name(),
        seq as f64 / fwd,
        100.0 * fraction
    );
    println!("{json}");
    if let Ok(path) = std::env::var("GLAM_BENCH_JSON") {
        std::fs::write(&path, format!("{json:#}\n")).expect("write GLAM_BENCH_JSON");
    }
}
