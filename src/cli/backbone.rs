//! `glam backbone`: a Qwen3 / Qwen3.5 backbone over a batch of tokens from a safetensors file.

use std::error::Error;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::ValueEnum;

use glam_model::{Backbone, BackboneInput, ModelError, Tokens};

use crate::model as glam_model;
use crate::tensor::{read_tensors, write_tensors, IntTensor, Tensor};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum BackendChoice {
    Cpu,
}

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
    #[arg(long, value_enum, default_value = "cpu")]
    backend: BackendChoice,
    /// Also write `hidden_states.0` (embeddings) .. `hidden_states.L` (normed final state).
    #[arg(long)]
    all_layers: bool,
    /// Also write the LM head's `logits` [B, T, vocab].
    #[arg(long)]
    logits: bool,
}

const INPUT_NAMES: [&str; 4] = [
    "input_ids",
    "inputs_embeds",
    "attention_mask",
    "position_ids",
];

/// Reads a `glam backbone` input file.
pub fn read_input(path: &Path) -> Result<BackboneInput, Box<dyn Error>> {
    let mut tensors = read_tensors(path)?;
    if let Some(name) = tensors.keys().find(|n| !INPUT_NAMES.contains(&n.as_str())) {
        return Err(format!(
            "{}: unexpected tensor '{name}' (expected {})",
            path.display(),
            INPUT_NAMES.join(", ")
        )
        .into());
    }
    let tokens = match (tensors.remove("input_ids"), tensors.remove("inputs_embeds")) {
        (Some(ids), None) => Tokens::Ids(ids.to_i64()?),
        (None, Some(e)) => Tokens::Embeds(e.to_f32()?),
        (Some(_), Some(_)) => {
            return Err(format!(
                "{}: give input_ids or inputs_embeds, not both",
                path.display()
            )
            .into())
        }
        (None, None) => {
            return Err(format!(
                "{}: neither input_ids nor inputs_embeds is present",
                path.display()
            )
            .into())
        }
    };
    let int = |t: Option<crate::tensor::FileTensor>| t.map(|t| t.to_i64()).transpose();
    Ok(BackboneInput {
        tokens,
        attention_mask: int(tensors.remove("attention_mask"))?,
        position_ids: int(tensors.remove("position_ids"))?,
    })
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
    let BackendChoice::Cpu = args.backend;
    let t = Instant::now();
    let model = Backbone::load(&args.model)?;
    let load_s = t.elapsed().as_secs_f64();
    let input = match &args.input {
        Some(p) => read_input(p)?,
        None => builtin_input(model.config.vocab_size),
    };
    let t = Instant::now();
    let out = model
        .forward(&input, args.all_layers, args.logits)
        .map_err(|e| match (&args.input, e) {
            (Some(p), ModelError::Input { name, reason }) => {
                format!("{}: {name}: {reason}", p.display()).into()
            }
            (_, e) => Box::<dyn Error>::from(e),
        })?;
    let run_s = t.elapsed().as_secs_f64();
    let mut named: Vec<(String, &Tensor)> =
        vec![("last_hidden_state".into(), &out.last_hidden_state)];
    named.extend(
        out.hidden_states
            .iter()
            .enumerate()
            .map(|(k, h)| (format!("hidden_states.{k}"), h)),
    );
    if let Some(l) = &out.logits {
        named.push(("logits".into(), l));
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
    Ok(())
}
