#!/usr/bin/env python3
"""Time `transformers` on the backbone config and length that `cargo bench --bench backbone` uses,
or on an encoder's feature step as `glam bench --encoder` times it.

  python scripts/bench_transformers.py [--config models/qwen3_5-0.8b/config.json] [--seq 1024]
                                       [--threads 2] [--runs 5] [--device cpu|cuda]
                                       [--dtype float32|bfloat16] [--json out.json]
  python scripts/bench_transformers.py --config models/siglip2-base-patch16-224/config.json --images 4

Random weights (f32 unless --dtype bfloat16), `inputs_embeds` of [1, seq, hidden], no cache, no gradients; prints the
median of `runs` timed forwards after one warm-up. For a `siglip` or `clip` config, the step is
`--images` views through the vision tower with its image embedding and the dense patch features
of docs/encoder.md, the same work as the engine's step.
"""
import argparse
import json
import statistics
import time

import torch
import transformers
from transformers import AutoConfig, AutoModel


def timed(step, args):
    """The median of `args.runs` timed calls of `step` (which returns its outputs) after one
    warm-up, each output checked finite."""
    sync = torch.cuda.synchronize if args.device.startswith("cuda") else (lambda: None)
    times = []
    with torch.inference_mode():
        for r in range(args.runs + 1):
            sync()
            t = time.perf_counter()
            outs = step()
            sync()
            s = time.perf_counter() - t
            assert all(torch.isfinite(o).all() for o in outs)
            print(f"  run {r}{' (warm-up)' if r == 0 else ''}: {s * 1e3:.1f} ms", flush=True)
            if r:
                times.append(s)
    return statistics.median(times)


def report(args, model, result):
    """Prints the figures with the versions and device, and writes them to --json."""
    result.update({
        "threads": args.threads, "dtype": args.dtype, "runs": args.runs,
        "torch": torch.__version__, "transformers": transformers.__version__,
        "attn_implementation": model.config._attn_implementation, "device": args.device,
        "device_name": torch.cuda.get_device_name() if args.device.startswith("cuda") else "cpu",
    })
    print(json.dumps(result))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default="models/qwen3_5-0.8b/config.json")
    ap.add_argument("--seq", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--device", default="cpu", help="cpu or cuda")
    ap.add_argument("--dtype", default="float32", choices=["float32", "bfloat16"])
    ap.add_argument("--images", type=int, default=4, help="views per encoder step")
    ap.add_argument("--json")
    args = ap.parse_args()

    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    # fp32 means fp32: no TF32 tensor-core products on CUDA.
    torch.backends.cuda.matmul.allow_tf32 = False
    torch.backends.cudnn.allow_tf32 = False
    dtype = getattr(torch, args.dtype)
    cfg = AutoConfig.from_pretrained(args.config)
    if cfg.model_type in ("siglip", "clip"):
        model = AutoModel.from_config(cfg, dtype=dtype).eval().to(args.device)
        v = cfg.vision_config
        pixels = torch.randn(args.images, v.num_channels, v.image_size, v.image_size, device=args.device, dtype=dtype)
        med = timed(lambda: dense_features(model, cfg.model_type, pixels), args)
        return report(args, model, {
            "config": args.config, "model_type": cfg.model_type, "images": args.images,
            "image_size": v.image_size, "step_ms_median": med * 1e3, "images_per_s": args.images / med,
        })
    text_cfg = getattr(cfg, "text_config", cfg)
    model = AutoModel.from_config(text_cfg, dtype=dtype).eval().to(args.device)
    embeds = torch.randn(1, args.seq, text_cfg.hidden_size, device=args.device, dtype=dtype)
    med = timed(lambda: (model(inputs_embeds=embeds, use_cache=False).last_hidden_state,), args)
    report(args, model, {
        "config": args.config, "model_type": text_cfg.model_type, "seq": args.seq,
        "forward_s_median": med, "tokens_per_s": args.seq / med,
    })


def dense_features(model, family, pixels):
    """The vision step: image embeddings and the dense patch features (docs/encoder.md), from
    the modules of a transformers SiglipModel or CLIPModel."""
    vm = model.vision_model
    out = vm(pixel_values=pixels, output_hidden_states=family == "clip")
    if family == "siglip":
        x = out.last_hidden_state  # post-normed
        att = vm.head.attention
        h = x.shape[-1]
        o = att.out_proj(x @ att.in_proj_weight[2 * h :].T + att.in_proj_bias[2 * h :])
        return out.pooler_output, o + vm.head.mlp(vm.head.layernorm(o))
    last = vm.encoder.layers[-1]
    o = last.self_attn.out_proj(last.self_attn.v_proj(last.layer_norm1(out.hidden_states[-2])))
    embeds = model.visual_projection(out.pooler_output)
    return embeds, model.visual_projection(vm.post_layernorm(o))[:, 1:]


if __name__ == "__main__":
    main()
