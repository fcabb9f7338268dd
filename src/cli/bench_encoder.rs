//! `glam bench --encoder CONFIG --random-weights`: one feature-service step, `--images` views
//! through the vision tower with the image embeddings and the dense patch features, on the CPU
//! or the GPU; p50/p90/p99 over repeated runs after warm-up.

use std::error::Error;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use crate::backend::{Backend, Cpu};
use crate::model::{Encoder, EncoderConfig};
use crate::tensor::random::uniform;
use crate::tensor::WeightDtype;

use super::backend::Selected;
use super::progress::percentile;

/// What one benchmark run measures.
pub struct Settings<'a> {
    pub config: &'a Path,
    pub images: usize,
    pub runs: usize,
    pub warmup: usize,
    pub json: Option<&'a Path>,
}

pub fn run(s: Settings, backend: Selected) -> Result<(), Box<dyn Error>> {
    let config = EncoderConfig::from_file(s.config)?;
    eprintln!(
        "building {} with random f32 weights ...",
        s.config.display()
    );
    let encoder = Encoder::random(config, 7, WeightDtype::F32)?;
    match &backend {
        Selected::Gpu(g) => time(
            &s,
            &encoder.on(g.clone()),
            format!("gpu: {}", g.adapter.name),
        )?,
        Selected::Cpu => {
            let cpu = Cpu::new(super::backend::precision());
            let device = format!(
                "cpu, {} threads, {}",
                rayon::current_num_threads(),
                cpu.precision().name()
            );
            time(&s, &encoder.on(Arc::new(cpu)), device)?
        }
    }
    backend.report();
    Ok(())
}

fn time<B: Backend>(s: &Settings, enc: &Encoder<B>, device: String) -> Result<(), Box<dyn Error>> {
    let v = &enc.config.vision;
    let pixels = uniform(
        1,
        "pixels",
        s.images * v.num_channels * v.image_size.pow(2),
        1.0,
    );
    let one = || -> Result<f64, Box<dyn Error>> {
        let start = Instant::now();
        let out = enc.encode_pixels(&pixels, s.images, false)?;
        if !out.patches.iter().chain(&out.embeds).all(|x| x.is_finite()) {
            return Err("non-finite output".into());
        }
        Ok(start.elapsed().as_secs_f64())
    };
    for i in 0..s.warmup {
        eprintln!("  warm-up {i}: {:.1} ms", one()? * 1e3);
    }
    let mut times = Vec::new();
    for i in 0..s.runs {
        let t = one()?;
        eprintln!("  run {i}: {:.1} ms", t * 1e3);
        times.push(t);
    }
    times.sort_by(f64::total_cmp);
    let (p50, p90, p99) = (
        percentile(&times, 0.5),
        percentile(&times, 0.9),
        percentile(&times, 0.99),
    );
    let source = format!("{} (random weights)", s.config.display());
    println!("| encoder | device | images | size | runs | p50 | p90 | p99 | images/s at p50 |");
    println!("|---|---|---|---|---|---|---|---|---|");
    println!(
        "| {source} | {device} | {} | {} | {} | {:.1} ms | {:.1} ms | {:.1} ms | {:.1} |",
        s.images,
        v.image_size,
        s.runs,
        p50 * 1e3,
        p90 * 1e3,
        p99 * 1e3,
        s.images as f64 / p50
    );
    if let Some(path) = s.json {
        let json = serde_json::json!({
            "encoder": source, "device": device, "images": s.images, "image_size": v.image_size,
            "runs": s.runs, "p50_ms": p50 * 1e3, "p90_ms": p90 * 1e3, "p99_ms": p99 * 1e3,
            "images_per_s": s.images as f64 / p50,
        });
        std::fs::write(path, format!("{json:#}\n"))?;
    }
    Ok(())
}
