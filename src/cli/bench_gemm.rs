//! `glam bench --gemm`: the GPU's linear-layer GEMM alone at a backbone's MLP shapes
//! (`[T, hidden] x [intermediate, hidden]ᵀ` and back), GFLOP/s per kernel, each product checked
//! against an f64 dot product on a few entries so that a figure is of a correct result.

use std::error::Error;
use std::path::Path;
use std::time::Instant;

use crate::backend::gpu::matmul::{linear, GpuWeight, WeightStorage};
use crate::backend::gpu::Gpu;
use crate::model::BackboneConfig;
use crate::tensor::random::uniform;

use super::progress::percentile;

/// One kernel at one shape.
struct Figure {
    kernel: &'static str,
    m: usize,
    n: usize,
    k: usize,
    gflops: f64,
    max_rel_err: f64,
}

fn measure(
    gpu: &Gpu,
    kernel: &'static str,
    storage: WeightStorage,
    (m, n, k): (usize, usize, usize),
    runs: usize,
) -> Result<Figure, Box<dyn Error>> {
    let x = uniform(11, "x", m * k, 1.0);
    let w = uniform(12, "w", n * k, 1.0);
    let (gx, gw) = (gpu.upload(&x), GpuWeight::upload(gpu, &w, n, k, storage));
    let y = gpu.output(m * n);
    // Warm-up (pipeline creation), then `runs` timings of 10 back-to-back products each.
    linear(gpu, &gx, m, &gw, None, &y);
    gpu.sync()?;
    let mut times = Vec::new();
    for _ in 0..runs {
        let start = Instant::now();
        for _ in 0..10 {
            linear(gpu, &gx, m, &gw, None, &y);
        }
        gpu.sync()?;
        times.push(start.elapsed().as_secs_f64() / 10.0);
    }
    times.sort_by(f64::total_cmp);
    let out = gpu.download(&y)?;
    let mut max_rel_err = 0.0f64;
    for &(i, j) in &[(0, 0), (m - 1, n - 1), (m / 2, n / 3), (m / 3, n / 2)] {
        let want: f64 = (0..k)
            .map(|t| f64::from(x[i * k + t]) * f64::from(w[j * k + t]))
            .sum();
        // Relative to the product's scale, sqrt(k) for unit-range operands.
        max_rel_err = max_rel_err.max((f64::from(out[i * n + j]) - want).abs() / (k as f64).sqrt());
    }
    if max_rel_err > 1e-2 {
        return Err(format!(
            "{kernel} at [{m}, {k}] x [{n}, {k}]ᵀ: wrong product (error {max_rel_err:.1e})"
        )
        .into());
    }
    Ok(Figure {
        kernel,
        m,
        n,
        k,
        gflops: 2.0 * (m * n * k) as f64 / percentile(&times, 0.5) / 1e9,
        max_rel_err,
    })
}

pub fn run(
    config: &Path,
    tokens: usize,
    runs: usize,
    json: Option<&Path>,
) -> Result<(), Box<dyn Error>> {
    let cfg = BackboneConfig::from_file(config)?;
    let (h, i) = (cfg.hidden_size, cfg.intermediate_size);
    let shapes = [(tokens, i, h), (tokens, h, i)];
    let gpu = Gpu::new(true)?;
    let mut figures = Vec::new();
    for &shape in &shapes {
        figures.push(measure(&gpu, "tiled f32", WeightStorage::F32, shape, runs)?);
        if gpu.has_f16() {
            let name = if gpu.matrix_tiles() {
                "matrix tiles f16"
            } else {
                "tiled f16 weights"
            };
            figures.push(measure(&gpu, name, WeightStorage::F16, shape, runs)?);
        }
    }
    if gpu.matrix_tiles() {
        // The tiled kernel with f16 weights on the same adapter, for the ratio.
        let mut tiled = Gpu::new(true)?;
        tiled.set_matrix_tiles(false);
        for &shape in &shapes {
            figures.push(measure(
                &tiled,
                "tiled f16 weights",
                WeightStorage::F16,
                shape,
                runs,
            )?);
        }
    }
    println!("| adapter | kernel | M | N | K | GFLOP/s (median of {runs}) | max error / sqrt(K) |");
    println!("|---|---|---|---|---|---|---|");
    for f in &figures {
        println!(
            "| {} | {} | {} | {} | {} | {:.1} | {:.1e} |",
            gpu.adapter.name, f.kernel, f.m, f.n, f.k, f.gflops, f.max_rel_err
        );
    }
    if let Some(path) = json {
        let rows: Vec<_> = figures
            .iter()
            .map(|f| {
                serde_json::json!({"kernel": f.kernel, "m": f.m, "n": f.n, "k": f.k,
                "gflops": f.gflops, "max_err_over_sqrt_k": f.max_rel_err})
            })
            .collect();
        let doc = serde_json::json!({"adapter": gpu.adapter.name, "driver": gpu.adapter.driver,
            "config": config.display().to_string(), "runs": runs, "figures": rows});
        std::fs::write(path, format!("{doc:#}\n"))?;
    }
    Ok(())
}
