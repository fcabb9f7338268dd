//! The backbone against `transformers` (fixtures of scripts/make_fixtures.py), on the CPU and on
//! the GPU: every layer's hidden state, the final state and (CPU) the logits, over valid
//! (unpadded) positions. A mismatch names the first layer that differs. Without any GPU adapter
//! the GPU cases say so and return.

mod common;

use common::{case, fixtures, model_dir, rel_err};
use std::sync::Arc;

use glam_engine::backend::cpu::Precision;
use glam_engine::backend::gpu::Gpu;
use glam_engine::model::{Backbone, BackboneInput};
use glam_engine::tensor::read_tensors;

/// The bound of the issue for f32 checkpoints.
const F32_TOL: f64 = 1e-5;
/// The bound for the bf16 checkpoint, against transformers on the same weights upcast to f32.
const BF16_TOL: f64 = 1e-4;

/// The CPU at `Precision::Bf16` may differ from transformers' f32 forward by at most this many
/// times transformers' own bf16 forward does (the bound of the issue), tensor by tensor.
const BF16_PATH_FACTOR: f64 = 1.5;

#[derive(Clone, Copy, PartialEq)]
enum Backend {
    Cpu,
    /// The CPU with bf16 products: `tol` is then a factor on transformers' bf16 error.
    CpuBf16,
    Gpu,
    /// The GPU with its storage-binding limit lowered to this many bytes, so that weights and
    /// batches take the paths that split them across bindings.
    GpuLimited(u64),
}

fn check(model: &str, name: &str, tol: f64, backend: Backend) {
    let backbone =
        Arc::new(Backbone::load(&model_dir(model)).unwrap_or_else(|e| panic!("{model}: {e}")));
    let input = BackboneInput::from_file(&case(model, name, "in")).unwrap();
    let out = match backend {
        Backend::Cpu => backbone.forward(&input, true, true).unwrap(),
        Backend::CpuBf16 => backbone
            .at_precision(Precision::Bf16)
            .forward(&input, true, true)
            .unwrap(),
        Backend::Gpu | Backend::GpuLimited(_) => match match backend {
            Backend::GpuLimited(bytes) => Gpu::with_max_binding(true, bytes).inspect(|g| {
                assert_eq!(g.max_binding(), bytes, "the device took the lowered limit")
            }),
            _ => Gpu::new(true),
        } {
            // f32 weights: the fixtures' bound holds to f32 rounding.
            Ok(mut gpu) => backbone
                .on(Arc::new({
                    gpu.set_f16_weights(false);
                    gpu
                }))
                .forward(&input, true, true)
                .unwrap(),
            Err(e) => return common::skip_gpu(e),
        },
    };
    let reference = read_tensors(&case(model, name, "ref")).unwrap();
    let keep: Option<Vec<bool>> = input
        .attention_mask
        .as_ref()
        .map(|m| m.data.iter().map(|&v| v == 1).collect());
    let h = backbone.config.hidden_size;

    let mut report = Vec::new();
    let mut first_bad = None;
    let layers = out.hidden_states.len();
    assert_eq!(
        layers,
        backbone.config.num_hidden_layers + 1,
        "one hidden state per layer plus the embeddings"
    );
    let mut compared = vec![];
    for (k, hs) in out.hidden_states.iter().enumerate() {
        compared.push((format!("hidden_states.{k}"), &hs.data, h));
    }
    compared.push(("last_hidden_state".into(), &out.last_hidden_state.data, h));
    if let Some(logits) = &out.logits {
        compared.push(("logits".into(), &logits.data, backbone.config.vocab_size));
    }
    let bf16_reference = (backend == Backend::CpuBf16).then(|| bf16_errors(model, name));
    for (tensor, data, row) in compared {
        let r = reference[&tensor].to_f32().unwrap();
        let err = rel_err(data, &r.data, row, keep.as_deref());
        let bound = match &bf16_reference {
            Some(torch) => {
                let e = torch.get(&tensor).unwrap_or_else(|| {
                    panic!("{model}.{name}: {tensor} has no transformers bf16 error")
                });
                tol * e
            }
            None => tol,
        };
        report.push(format!(
            "  {tensor:<20} rel err {err:.2e} (bound {bound:.2e})"
        ));
        if err > bound && first_bad.is_none() {
            first_bad = Some(tensor);
        }
    }
    let report = report.join("\n");
    let device = match backend {
        Backend::Cpu => "",
        Backend::CpuBf16 => " (cpu, bf16 products)",
        _ => " (gpu)",
    };
    println!("{model}.{name}{device}:\n{report}");
    if let Some(t) = first_bad {
        panic!("{model}.{name}{device}: first tensor over its bound is {t}\n{report}");
    }
}

/// transformers' bf16 forward's relative error against its f32 one, per tensor, as
/// scripts/make_fixtures.py recorded it next to the case.
fn bf16_errors(model: &str, name: &str) -> std::collections::HashMap<String, f64> {
    let path = fixtures()
        .join("cases")
        .join(format!("{model}.{name}.bf16.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["rel_err"]
        .as_object()
        .unwrap_or_else(|| panic!("{}: no rel_err object", path.display()))
        .iter()
        .map(|(k, e)| (k.clone(), e.as_f64().unwrap()))
        .collect()
}

#[test]
fn qwen3_ids() {
    check("qwen3-tiny", "ids", F32_TOL, Backend::Cpu);
}

#[test]
fn qwen3_ids_gpu() {
    check("qwen3-tiny", "ids", F32_TOL, Backend::Gpu);
}

#[test]
fn qwen3_padded_batch_tied_head_sharded() {
    check("qwen3-tiny", "padded", F32_TOL, Backend::Cpu);
}

#[test]
fn qwen3_padded_batch_tied_head_sharded_gpu() {
    check("qwen3-tiny", "padded", F32_TOL, Backend::Gpu);
}

/// 16 KiB: every linear weight in two blocks, and each sequence of the batch of three alone.
#[test]
fn qwen3_padded_batch_split_across_bindings_gpu() {
    check(
        "qwen3-tiny",
        "padded",
        F32_TOL,
        Backend::GpuLimited(16 << 10),
    );
}

#[test]
fn qwen3_5_embeds_three_position_rows() {
    check("qwen3_5-tiny", "embeds_mrope", F32_TOL, Backend::Cpu);
}

#[test]
fn qwen3_5_embeds_three_position_rows_gpu() {
    check("qwen3_5-tiny", "embeds_mrope", F32_TOL, Backend::Gpu);
}

#[test]
fn qwen3_5_padded_batch() {
    check("qwen3_5-tiny", "padded", F32_TOL, Backend::Cpu);
}

#[test]
fn qwen3_5_padded_batch_gpu() {
    check("qwen3_5-tiny", "padded", F32_TOL, Backend::Gpu);
}

/// 384 KiB: the delta rule's chunk buffers of one sequence fit, those of two do not.
#[test]
fn qwen3_5_padded_batch_split_across_bindings_gpu() {
    check(
        "qwen3_5-tiny",
        "padded",
        F32_TOL,
        Backend::GpuLimited(384 << 10),
    );
}

#[test]
fn qwen3_5_one_position_row() {
    check("qwen3_5-tiny", "positions_1d", F32_TOL, Backend::Cpu);
}

#[test]
fn qwen3_5_one_position_row_gpu() {
    check("qwen3_5-tiny", "positions_1d", F32_TOL, Backend::Gpu);
}

#[test]
fn qwen3_5_text_bf16_with_f32_tensors() {
    check("qwen3_5-text-bf16", "ids", BF16_TOL, Backend::Cpu);
}

#[test]
fn qwen3_5_text_bf16_with_f32_tensors_gpu() {
    check("qwen3_5-text-bf16", "ids", BF16_TOL, Backend::Gpu);
}

#[test]
fn qwen3_ids_bf16_products() {
    check("qwen3-tiny", "ids", BF16_PATH_FACTOR, Backend::CpuBf16);
}

#[test]
fn qwen3_padded_batch_bf16_products() {
    check("qwen3-tiny", "padded", BF16_PATH_FACTOR, Backend::CpuBf16);
}

#[test]
fn qwen3_5_embeds_bf16_products() {
    check(
        "qwen3_5-tiny",
        "embeds_mrope",
        BF16_PATH_FACTOR,
        Backend::CpuBf16,
    );
}

#[test]
fn qwen3_5_padded_batch_bf16_products() {
    check("qwen3_5-tiny", "padded", BF16_PATH_FACTOR, Backend::CpuBf16);
}

#[test]
fn qwen3_5_text_bf16_checkpoint_bf16_products() {
    check(
        "qwen3_5-text-bf16",
        "ids",
        BF16_PATH_FACTOR,
        Backend::CpuBf16,
    );
}
