#!/usr/bin/env python3
"""Build the tiny backbone checkpoints under tests/fixtures/ and record transformers' outputs.

Every checkpoint is a Hugging Face model directory written by `save_pretrained` (or, for the bf16
one, by `safetensors` from the same state dict), and every case is a pair of files:

  cases/<model>.<case>.in.safetensors   inputs as `glam backbone` reads them
  cases/<model>.<case>.ref.safetensors  transformers' hidden_states.K, last_hidden_state, logits
  cases/<model>.<case>.bf16.json        transformers' bf16 forward's error on each of those

Run from the repository root with the pinned requirements of scripts/requirements.txt:
  python scripts/make_fixtures.py
It also writes the small model shipped in models/qwen3_5-tiny/.
"""
import copy
import json
import math
import shutil
from pathlib import Path

import torch
import transformers
from safetensors.torch import load_file, save_file
from transformers import (
    Qwen3Config,
    Qwen3ForCausalLM,
    Qwen3_5Config,
    Qwen3_5ForCausalLM,
    Qwen3_5ForConditionalGeneration,
    Qwen3_5TextConfig,
)

ROOT = Path(__file__).resolve().parent.parent
FIX = ROOT / "tests" / "fixtures"
CASES = FIX / "cases"
VOCAB = 160


def draw_param(name: str, p: torch.Tensor, gen: torch.Generator, zero_centred_norms: bool) -> None:
    """Draws one backbone parameter at random, so that no weight is a default (zeros, ones) that
    hides a bug. Norm weights are drawn near 0 where the norm scales by (1 + w) (Qwen3.5), else near 1."""
    if name.endswith("A_log"):
        p.copy_(torch.empty(p.shape).uniform_(0.01, 16, generator=gen).log())
    elif name.endswith("dt_bias"):
        p.copy_(torch.randn(p.shape, generator=gen) * 0.5 + 1.0)
    elif "linear_attn.norm" in name:  # w * x_hat * silu(z)
        p.copy_(1.0 + 0.2 * torch.randn(p.shape, generator=gen))
    elif "norm" in name and p.ndim == 1:
        p.copy_((0.0 if zero_centred_norms else 1.0) + 0.2 * torch.randn(p.shape, generator=gen))
    elif "conv1d" in name:
        p.copy_(0.5 * torch.randn(p.shape, generator=gen))
    elif "embed_tokens" in name:
        p.copy_(torch.randn(p.shape, generator=gen))
    elif p.ndim >= 2:
        p.copy_(torch.randn(p.shape, generator=gen) / math.sqrt(math.prod(p.shape[1:])))
    else:
        p.copy_(0.1 * torch.randn(p.shape, generator=gen))


def randomize(model: torch.nn.Module, gen: torch.Generator) -> None:
    """Every parameter of a transformers model drawn by `draw_param`."""
    qwen3_5 = isinstance(model, (Qwen3_5ForCausalLM, Qwen3_5ForConditionalGeneration))
    with torch.no_grad():
        for name, p in model.named_parameters():
            draw_param(name, p, gen, qwen3_5 and "visual" not in name)


def outputs(model, text_model, inputs: dict) -> dict:
    """Every hidden state, the last one (after the final norm), and the logits."""
    with torch.no_grad():
        out = model(**inputs, output_hidden_states=True)
        base = text_model(**inputs)
    got = {f"hidden_states.{k}": h.contiguous() for k, h in enumerate(out.hidden_states)}
    got["last_hidden_state"] = base.last_hidden_state.contiguous()
    got["logits"] = out.logits.contiguous()
    return got


def bf16_errors(model, text_model, inputs: dict, ref: dict) -> dict:
    """transformers' own bf16 forward against its f32 one, on the same inputs: per tensor,
    ||bf16 - f32|| / ||f32|| over the valid positions. The engine's bf16 path is held to this."""
    name = next(n for n, m in model.named_modules() if m is text_model)
    half = copy.deepcopy(model).to(torch.bfloat16)
    cast = {k: v.to(torch.bfloat16) if v.is_floating_point() else v for k, v in inputs.items()}
    got = outputs(half, half.get_submodule(name), cast)
    mask = inputs.get("attention_mask")
    errors = {}
    for k, r in ref.items():
        r, g = r.double(), got[k].double()
        if mask is not None:
            keep = mask.bool()
            r, g = r[keep], g[keep]
        errors[k] = ((g - r).norm() / r.norm()).item()
    return errors


def run_reference(model, text_model, inputs: dict) -> tuple[dict, dict]:
    """transformers' outputs for one case, and its bf16 forward's error on them."""
    ref = outputs(model, text_model, inputs)
    return ref, bf16_errors(model, text_model, inputs, ref)


def save_case(model_name: str, case: str, inputs: dict, reference: tuple[dict, dict]) -> None:
    ref, errors = reference
    CASES.mkdir(parents=True, exist_ok=True)
    save_file({k: v.contiguous() for k, v in inputs.items()}, CASES / f"{model_name}.{case}.in.safetensors")
    save_file({k: v.float().contiguous() for k, v in ref.items()}, CASES / f"{model_name}.{case}.ref.safetensors")
    record = {"reference": f"transformers {transformers.__version__} (torch {torch.__version__}) in bf16 "
                           "against itself in f32, same weights and inputs; valid positions",
              "rel_err": errors}
    (CASES / f"{model_name}.{case}.bf16.json").write_text(json.dumps(record, indent=1) + "\n")


def padded_mask(batch: int, seq: int, left: list, right: list) -> torch.Tensor:
    mask = torch.ones(batch, seq, dtype=torch.int64)
    for b in range(batch):
        if left[b]:
            mask[b, : left[b]] = 0
        if right[b]:
            mask[b, seq - right[b]:] = 0
    return mask


def qwen3_tiny(gen):
    cfg = Qwen3Config(
        vocab_size=VOCAB, hidden_size=64, intermediate_size=80, num_hidden_layers=3,
        num_attention_heads=4, num_key_value_heads=2, head_dim=16, rms_norm_eps=1e-6,
        rope_parameters={"rope_type": "default", "rope_theta": 10000.0},
        tie_word_embeddings=True, max_position_embeddings=512,
    )
    model = Qwen3ForCausalLM(cfg).float().eval()
    randomize(model, gen)
    model.tie_weights()
    out = FIX / "qwen3-tiny"
    shutil.rmtree(out, ignore_errors=True)
    model.save_pretrained(out, max_shard_size="150KB")
    assert (out / "model.safetensors.index.json").exists(), "the qwen3 fixture must be sharded"

    ids = torch.randint(0, VOCAB, (2, 37), generator=gen)
    save_case("qwen3-tiny", "ids", {"input_ids": ids}, run_reference(model, model.model, {"input_ids": ids}))

    ids = torch.randint(0, VOCAB, (3, 29), generator=gen).to(torch.int32)
    mask = padded_mask(3, 29, left=[5, 0, 0], right=[0, 7, 0])
    inputs = {"input_ids": ids.long(), "attention_mask": mask}
    ref = run_reference(model, model.model, inputs)
    save_case("qwen3-tiny", "padded", {"input_ids": ids, "attention_mask": mask.to(torch.int32)}, ref)


def qwen3_5_text_config(**kw):
    base = dict(
        vocab_size=VOCAB, hidden_size=64, intermediate_size=80, num_hidden_layers=4,
        num_attention_heads=4, num_key_value_heads=2, head_dim=48, rms_norm_eps=1e-6,
        linear_conv_kernel_dim=4, linear_key_head_dim=16, linear_value_head_dim=24,
        linear_num_key_heads=2, linear_num_value_heads=4, max_position_embeddings=1024,
        rope_parameters={"rope_type": "default", "rope_theta": 10000.0, "partial_rotary_factor": 0.25,
                         "mrope_section": [2, 2, 2], "mrope_interleaved": True},
        tie_word_embeddings=True,
    )
    base.update(kw)
    return base


def qwen3_5_tiny(gen):
    """The multimodal layout: nested text_config, `model.language_model.` names, vision and MTP tensors."""
    cfg = Qwen3_5Config(
        text_config=qwen3_5_text_config(),
        vision_config=dict(depth=1, hidden_size=16, intermediate_size=32, num_heads=2, out_hidden_size=64,
                           patch_size=4, num_position_embeddings=16),
        tie_word_embeddings=True,
    )
    model = Qwen3_5ForConditionalGeneration(cfg).float().eval()
    randomize(model, gen)
    model.tie_weights()
    out = FIX / "qwen3_5-tiny"
    shutil.rmtree(out, ignore_errors=True)
    model.save_pretrained(out)
    # Published Qwen3.5 files also carry multi-token-prediction tensors, which the backbone ignores.
    tensors = load_file(out / "model.safetensors")
    tensors["mtp.fc.weight"] = torch.randn(64, 128, generator=gen)
    save_file(tensors, out / "model.safetensors", metadata={"format": "pt"})
    text = model.model.language_model

    seq = 150  # several delta-rule chunks of 64, not a multiple of 64
    embeds = torch.randn(2, seq, 64, generator=gen)
    t = torch.arange(seq)
    rows = torch.stack([
        torch.stack([t, t // 3 + 5, torch.randint(0, 40, (seq,), generator=gen)]),
        torch.stack([t + 2, torch.randint(0, 60, (seq,), generator=gen), t % 7]),
    ], dim=1)  # [3, B, T]
    inputs = {"inputs_embeds": embeds, "position_ids": rows}
    save_case("qwen3_5-tiny", "embeds_mrope", inputs, run_reference(model, text, inputs))

    seq = 97
    ids = torch.randint(0, VOCAB, (2, seq), generator=gen)
    mask = padded_mask(2, seq, left=[9, 0], right=[0, 13])
    inputs = {"input_ids": ids, "attention_mask": mask}
    save_case("qwen3_5-tiny", "padded", inputs, run_reference(model, text, inputs))

    ids = torch.randint(0, VOCAB, (1, 70), generator=gen)
    pos = (torch.arange(70) + 3)[None]  # one row [B, T]: the same position on all three sections
    inputs = {"input_ids": ids, "position_ids": pos}
    save_case("qwen3_5-tiny", "positions_1d", inputs, run_reference(model, text, inputs))


def qwen3_5_text_bf16(gen):
    """`qwen3_5_text` saved in bf16 with f32 A_log and DeltaNet norm, as the published files are."""
    cfg = Qwen3_5TextConfig(**qwen3_5_text_config(
        head_dim=32, linear_num_value_heads=2, linear_value_head_dim=16, tie_word_embeddings=False,
        rope_parameters={"rope_type": "default", "rope_theta": 1e6, "partial_rotary_factor": 0.5,
                         "mrope_section": [3, 3, 2], "mrope_interleaved": True},
    ))
    model = Qwen3_5ForCausalLM(cfg).float().eval()
    randomize(model, gen)
    out = FIX / "qwen3_5-text-bf16"
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    cfg.save_pretrained(out)
    keep_f32 = lambda name: name.endswith("A_log") or "linear_attn.norm" in name
    state = {k: (v if keep_f32(k) else v.to(torch.bfloat16)).contiguous() for k, v in model.state_dict().items()}
    save_file(state, out / "model.safetensors", metadata={"format": "pt"})
    # The reference runs in f32 on exactly the stored values.
    model.load_state_dict({k: v.float() for k, v in state.items()})

    ids = torch.randint(0, VOCAB, (2, 81), generator=gen)
    inputs = {"input_ids": ids}
    save_case("qwen3_5-text-bf16", "ids", inputs, run_reference(model, model.model, inputs))


def shipped_tiny(gen):
    """The small Qwen3.5 backbone shipped under models/ for the default `glam backbone` run."""
    cfg = Qwen3_5TextConfig(**qwen3_5_text_config(
        hidden_size=128, intermediate_size=256, num_hidden_layers=4, num_attention_heads=4,
        num_key_value_heads=2, head_dim=64, linear_key_head_dim=32, linear_value_head_dim=32,
        linear_num_key_heads=2, linear_num_value_heads=4, vocab_size=512,
        rope_parameters={"rope_type": "default", "rope_theta": 1e7, "partial_rotary_factor": 0.25,
                         "mrope_section": [3, 3, 2], "mrope_interleaved": True},
    ))
    model = Qwen3_5ForCausalLM(cfg).eval()
    randomize(model, gen)
    out = ROOT / "models" / "qwen3_5-tiny"
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    cfg.save_pretrained(out)
    state = {k: v.to(torch.bfloat16).contiguous() if not (k.endswith("A_log") or "linear_attn.norm" in k) else v
             for k, v in model.state_dict().items() if k != "lm_head.weight"}
    save_file(state, out / "model.safetensors", metadata={"format": "pt"})


def main():
    torch.set_num_threads(2)
    gen = torch.Generator().manual_seed(20261214)
    shutil.rmtree(CASES, ignore_errors=True)
    qwen3_tiny(gen)
    qwen3_5_tiny(gen)
    qwen3_5_text_bf16(gen)
    shipped_tiny(gen)
    total = sum(f.stat().st_size for f in FIX.rglob("*") if f.is_file())
    print(f"fixtures: {total / 1e6:.2f} MB under {FIX}")
    print(json.dumps(sorted(str(p.relative_to(FIX)) for p in FIX.rglob("*") if p.is_file()), indent=1))


if __name__ == "__main__":
    main()
