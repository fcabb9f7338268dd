//! `glam predict`: GLaM over a batch of prediction samples, with scores when targets are given.

use std::error::Error;
use std::path::PathBuf;
use std::time::Instant;

use crate::model::{Glam, GlamBatch, ModelError};

use super::backend::BackendChoice;

#[derive(clap::Args)]
pub struct Args {
    /// Model directory (config.json, model.safetensors, glam.json, glam.safetensors, tokenizer.json).
    #[arg(long, default_value = "models/glam-tiny")]
    model: PathBuf,
    /// Samples (README, "glam predict"). Default: the model directory's example.in.safetensors.
    #[arg(long)]
    input: Option<PathBuf>,
    /// Where to write future_map, waypoint_latents, waypoints (and scores with targets).
    #[arg(long, default_value = "predict_out.safetensors")]
    output: PathBuf,
    #[arg(long, value_enum, env = "GLAM_BACKEND", default_value = "auto")]
    backend: BackendChoice,
    /// The goal as text, tokenized by the model's tokenizer.json, for every sample (replaces
    /// goal_ids and goal_mask).
    #[arg(long)]
    goal: Option<String>,
}

fn fmt(v: Option<f32>) -> String {
    v.map_or("undefined".into(), |v| format!("{v:.5}"))
}

pub fn run(args: Args) -> Result<(), Box<dyn Error>> {
    let backend = super::backend::select_backend(args.backend)?;
    let t = Instant::now();
    let mut model = Glam::load(&args.model)?;
    backend.place(&mut model, args.backend);
    let load_s = t.elapsed().as_secs_f64();
    let goal = args
        .goal
        .as_deref()
        .map(|g| model.tokenize(g))
        .transpose()?;
    let input = args
        .input
        .clone()
        .unwrap_or_else(|| args.model.join("example.in.safetensors"));
    let batch = GlamBatch::from_file(&input, &model.config, goal.as_deref())?;
    let t = Instant::now();
    let out = model.run_batch(&batch).map_err(|e| match e {
        ModelError::Input { name, reason } => {
            format!("{}: tensor '{name}': {reason}", input.display()).into()
        }
        e => Box::<dyn Error>::from(e),
    })?;
    let run_s = t.elapsed().as_secs_f64();
    out.write(&args.output)?;

    let b = batch.samples.len();
    println!("| field | value |\n|---|---|");
    println!(
        "| model | {} ({}, hidden {}) |",
        args.model.display(),
        model.backbone.config.model_type,
        model.backbone.config.hidden_size
    );
    println!(
        "| input | {} ({b} samples, F = {}, Q = {}) |",
        input.display(),
        model.config.f,
        batch.queries
    );
    if let Some(g) = &args.goal {
        println!("| goal | {g:?} -> ids {:?} |", goal.unwrap_or_default());
    }
    println!("| load | {load_s:.3} s |");
    println!(
        "| predict | {run_s:.3} s ({:.1} ms per sample) |",
        1e3 * run_s / b as f64
    );
    println!("| output | {} |", args.output.display());
    if let Some(scores) = &out.scores {
        println!("\n| sample | loss | loss_map | loss_waypoint | translation error (m) | heading error (deg) |");
        println!("|---|---|---|---|---|---|");
        for (i, s) in scores.iter().enumerate() {
            println!(
                "| {i} | {} | {} | {} | {} | {} |",
                fmt(s.loss),
                fmt(s.loss_map),
                fmt(s.loss_waypoint),
                fmt(s.translation_error_m),
                fmt(s.heading_error_deg)
            );
        }
    }
    backend.report();
    Ok(())
}
