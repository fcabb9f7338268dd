#!/usr/bin/env python3
"""PyTorch's matmul at a backbone's MLP shapes, the GEMM ceiling the engine's kernels are held to.

  python scripts/gemm_ceiling.py [--config models/qwen3_5-0.8b/config.json] [--tokens 1024]
                                 [--device cuda] [--threads N] [--runs 10] [--json out.json]

`[T, hidden] x [hidden, intermediate]` and `[T, intermediate] x [intermediate, hidden]`, in fp32
(TF32 off) and bf16; median TFLOP/s of `runs` timings of 10 back-to-back products after warm-up.
The shapes are those `glam bench --gemm` times.
"""
import argparse
import json
import statistics
import time

import torch


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default="models/qwen3_5-0.8b/config.json")
    ap.add_argument("--tokens", type=int, default=1024)
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--threads", type=int, help="CPU threads (default: torch's)")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--json")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    cfg = json.load(open(args.config))
    cfg = cfg.get("text_config", cfg)
    h, i, t = cfg["hidden_size"], cfg["intermediate_size"], args.tokens
    torch.backends.cuda.matmul.allow_tf32 = False
    sync = torch.cuda.synchronize if args.device.startswith("cuda") else (lambda: None)
    rows = []
    for m, n, k in [(t, i, h), (t, h, i)]:
        for dtype in [torch.float32, torch.bfloat16]:
            a = torch.randn(m, k, device=args.device, dtype=dtype)
            b = torch.randn(k, n, device=args.device, dtype=dtype)
            a @ b
            sync()
            times = []
            for _ in range(args.runs):
                start = time.perf_counter()
                for _ in range(10):
                    a @ b
                sync()
                times.append((time.perf_counter() - start) / 10)
            tflops = 2 * m * n * k / statistics.median(times) / 1e12
            rows.append({"m": m, "n": n, "k": k, "dtype": str(dtype).removeprefix("torch."), "tflops": tflops})
            print(f"  [{m}, {k}] x [{k}, {n}] {rows[-1]['dtype']}: {tflops:.1f} TFLOP/s", flush=True)
    result = {
        "config": args.config, "tokens": t, "runs": args.runs, "torch": torch.__version__,
        "device": torch.cuda.get_device_name() if args.device.startswith("cuda") else "cpu",
        "figures": rows,
    }
    print(json.dumps(result))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
