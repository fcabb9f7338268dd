#!/usr/bin/env python3
"""Time `transformers` on the backbone config and length that `cargo bench --bench backbone` uses.

  python scripts/bench_transformers.py [--config models/qwen3_5-0.8b/config.json] [--seq 1024]
                                       [--threads 2] [--runs 5] [--device cpu|cuda]
                                       [--dtype float32|bfloat16] [--json out.json]

Random weights (f32 unless --dtype bfloat16), `inputs_embeds` of [1, seq, hidden], no cache, no gradients; prints the
median of `runs` timed forwards after one warm-up.
"""
import argparse
import json
import statistics
import time

import torch
import transformers
from transformers import AutoConfig, AutoModel


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default="models/qwen3_5-0.8b/config.json")
    ap.add_argument("--seq", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--device", default="cpu", help="cpu or cuda")
    ap.add_argument("--dtype", default="float32", choices=["float32", "bfloat16"])
    ap.add_argument("--json")
    args = ap.parse_args()

    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    cfg = AutoConfig.from_pretrained(args.config)
    text_cfg = getattr(cfg, "text_config", cfg)
    dtype = getattr(torch, args.dtype)
    # fp32 means fp32: no TF32 tensor-core products on CUDA.
    torch.backends.cuda.matmul.allow_tf32 = False
    torch.backends.cudnn.allow_tf32 = False
    model = AutoModel.from_config(text_cfg, dtype=dtype).eval().to(args.device)
    embeds = torch.randn(1, args.seq, text_cfg.hidden_size, device=args.device, dtype=dtype)
    sync = torch.cuda.synchronize if args.device.startswith("cuda") else (lambda: None)
    times = []
    with torch.inference_mode():
        for r in range(args.runs + 1):
            sync()
            t = time.perf_counter()
            out = model(inputs_embeds=embeds, use_cache=False).last_hidden_state
            sync()
            s = time.perf_counter() - t
            assert torch.isfinite(out).all()
            print(f"  run {r}{' (warm-up)' if r == 0 else ''}: {s:.3f} s", flush=True)
            if r:
                times.append(s)
    med = statistics.median(times)
    result = {
        "config": args.config, "model_type": text_cfg.model_type, "seq": args.seq, "threads": args.threads,
        "dtype": args.dtype,
        "runs": args.runs, "forward_s_median": med, "tokens_per_s": args.seq / med,
        "torch": torch.__version__, "transformers": transformers.__version__,
        "attn_implementation": model.config._attn_implementation, "device": args.device,
        "device_name": torch.cuda.get_device_name() if args.device.startswith("cuda") else "cpu",
    }
    print(json.dumps(result))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
