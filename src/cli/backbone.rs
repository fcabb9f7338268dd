//! `glam backbone`: a Qwen3 / Qwen3.5 backbone over a batch of tokens from a safetensors file.

use std::error::Error;
use std::path::PathBuf;
use std::time::Instant;

use crate::model::{Backbone, BackboneInput, ModelError};

use super::backend::BackendChoice;
use crate::tensor::{write_tensors, IntTensor, OutTensor};

#[derive(clap::Args)]
pub struct Args {
    /// Model directory (config.json + safetensors).
    #[arg(long, default_value = "models/qwen3_5-tiny")]
    model: PathBuf,
    /// Inputs: `input_ids` [B, T] or `inputs_embeds` [B, T, hidden], optional `attention_mask`
    /// [B, T] and `position_ids` [B, T] or [3, B, T]. Without it, a built-in prompt of 64 ids.
    #[arg(long)]
    input: Option<PathBuf>,
    /// Where to write `last_hidden_state` (and `hidden_states.K`, `logits` when asked).
    #[arg(long, default_value = "backbone_out.safetensors")]
    output: PathBuf,
    #[arg(long, value_enum, env = "GLAM_BACKEND", default_value = "cpu")]
    backend: BackendChoice,
    /// Also write `hidden_states.0` (embeddings) .. `hidden_states.L` (normed final state).
    #[arg(long)]
    all_layers: bool,
    /// Also write the LM head's `logits` [B, T, vocab].
    #[arg(long)]
    logits: bool,
}

/// A fixed prompt of 64 ids for the default run, drawn by a small LCG so it is the same everywhere.
fn builtin_input(vocab: usize) -> BackboneInput {
    let mut s: u64 = 0x5eed;
    let ids = (0..64)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 33) % vocab as u64) as i64
        })
        .collect();
    BackboneInput::ids(IntTensor::new(&[1, 64], ids))
}

pub fn run(args: Args) -> Result<(), Box<dyn Error>> {
    let backend = super::backend::select_backend(args.backend)?;
    let t = Instant::now();
    let model = std::sync::Arc::new(super::backend::at_precision(Backbone::load(&args.model)?));
    let on_gpu = match &backend {
        super::backend::Selected::Gpu(g) => Some(model.on(g.clone())),
        super::backend::Selected::Cpu => None,
    };
    let load_s = t.elapsed().as_secs_f64();
    let input = match &args.input {
        Some(p) => BackboneInput::from_file(p)?,
        None => builtin_input(model.config.vocab_size),
    };
    let t = Instant::now();
    let result = match &on_gpu {
        Some(g) => g.forward(&input, args.all_layers, args.logits),
        None => model.forward(&input, args.all_layers, args.logits),
    };
    let out = result.map_err(|e| match (&args.input, e) {
        (Some(p), ModelError::Input { name, reason }) => {
            format!("{}: {name}: {reason}", p.display()).into()
        }
        (_, e) => Box::<dyn Error>::from(e),
    })?;
    let run_s = t.elapsed().as_secs_f64();
    let mut named: Vec<(String, OutTensor)> = vec![(
        "last_hidden_state".into(),
        OutTensor::F32(&out.last_hidden_state),
    )];
    for (k, h) in out.hidden_states.iter().enumerate() {
        named.push((format!("hidden_states.{k}"), OutTensor::F32(h)));
    }
    if let Some(l) = &out.logits {
        named.push(("logits".into(), OutTensor::F32(l)));
    }
    write_tensors(&args.output, &named)?;

    let [b, t_len, _] = out.last_hidden_state.shape[..] else {
        unreachable!()
    };
    let c = &model.config;
    println!("| field | value |\n|---|---|");
    println!(
        "| model | {} ({}, {} layers, hidden {}) |",
        args.model.display(),
        c.model_type,
        c.num_hidden_layers,
        c.hidden_size
    );
    println!(
        "| weights in memory | {:.1} MB |",
        model.weight_bytes() as f64 / 1e6
    );
    println!(
        "| input | {} |",
        args.input
            .as_ref()
            .map_or("built-in prompt [1, 64]".into(), |p| p
                .display()
                .to_string())
    );
    println!("| tokens | {} x {} |", b, t_len);
    println!("| load | {:.3} s |", load_s);
    println!(
        "| forward | {:.3} s ({:.1} tokens/s, {} threads) |",
        run_s,
        (b * t_len) as f64 / run_s,
        rayon::current_num_threads()
    );
    println!(
        "| output | {} ({}) |",
        args.output.display(),
        named
            .iter()
            .map(|(n, _)| n.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    backend.report();
    Ok(())
}
