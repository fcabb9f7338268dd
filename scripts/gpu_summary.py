#!/usr/bin/env python3
"""The README's GPU table from a scripts/gpu_check.sh results folder.

  python scripts/gpu_summary.py RESULTS > RESULTS/summary.md

Every figure comes from a file of that folder; a step that failed or did not run says so.
"""
import json
import pathlib
import re
import sys


def load(path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def main():
    out = pathlib.Path(sys.argv[1])
    smi = (out / "nvidia-smi.csv").read_text().strip().splitlines() if (out / "nvidia-smi.csv").exists() else []
    print("# GPU hardware check\n")
    print(f"Card (nvidia-smi): {smi[1] if len(smi) > 1 else 'not read'}\n")
    devices = (out / "devices.log").read_text() if (out / "devices.log").exists() else "not run\n"
    print("## Adapters (`glam devices`)\n")
    print(devices)
    print("## Parity tests on the adapter\n")
    print("| test binary | result |\n|---|---|")
    for t in ["gpu_ops", "gpu_resources", "backbone_parity", "glam_parity"]:
        log = out / f"test-{t}.log"
        text = log.read_text() if log.exists() else ""
        result = re.findall(r"test result: .*", text)
        print(f"| {t} | {result[-1] if result else 'did not finish (see test-' + t + '.log)'} |")
    print("\n## One prediction at Qwen3.5-0.8B shapes (random weights, 64 queries)\n")
    print("| T | engine p50 (ms) | transformers fp32 (ms) | transformers bf16 (ms) | engine / fp32 | engine / bf16 |")
    print("|---|---|---|---|---|---|")
    for t in [1024, 4096]:
        g = load(out / f"glam-bench-T{t}.json")
        f32 = load(out / f"torch-T{t}-float32.json")
        bf16 = load(out / f"torch-T{t}-bfloat16.json")
        e = g["p50_ms"] if g else None
        a = f32["forward_s_median"] * 1e3 if f32 else None
        b = bf16["forward_s_median"] * 1e3 if bf16 else None
        cell = lambda v: f"{v:.1f}" if v is not None else "missing"
        ratio = lambda x, y: f"{x / y:.2f}x" if x is not None and y is not None else "missing"
        print(f"| {t} | {cell(e)} | {cell(a)} | {cell(b)} | {ratio(e, a)} | {ratio(e, b)} |")
    print("\n## GEMM at the MLP shapes (M = 1024)\n")
    gemm = load(out / "glam-gemm.json")
    torch_gemm = load(out / "torch-gemm.json")
    ceiling = {}
    for r in (torch_gemm or {}).get("figures", []):
        ceiling[(r["m"], r["n"], r["k"], r["dtype"])] = r["tflops"]
    print("| kernel | M | N | K | engine TFLOP/s | PyTorch fp32 | PyTorch bf16 | engine / fp32 | engine / bf16 |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in (gemm or {}).get("figures", []):
        tf = r["gflops"] / 1e3
        f32 = ceiling.get((r["m"], r["n"], r["k"], "float32"))
        bf16 = ceiling.get((r["m"], r["n"], r["k"], "bfloat16"))
        fmt = lambda v: f"{v:.1f}" if v is not None else "missing"
        rat = lambda v: f"{tf / v:.0%}" if v else "missing"
        print(f"| {r['kernel']} | {r['m']} | {r['n']} | {r['k']} | {tf:.1f} | {fmt(f32)} | {fmt(bf16)} | {rat(f32)} | {rat(bf16)} |")
    if not gemm:
        print("| (glam bench --gemm did not finish) | | | | | | | | |")
    print("\n## Where the GPU time goes (T = 1024, `glam --profile bench`, all runs)\n")
    log = out / "glam-bench-T1024.log"
    rows = [l for l in (log.read_text().splitlines() if log.exists() else []) if l.startswith("| ")]
    profile = [l for l in rows if re.match(r"\| [a-z_0-9]+ \| [0-9.]+ ms \|", l)]
    print("| op | GPU time | share | dispatches | per dispatch |\n|---|---|---|---|---|")
    for l in profile[:12]:
        print(l)
    print("\n## Steps\n")
    print("| step | exit status | seconds |\n|---|---|---|")
    for line in (out / "steps.jsonl").read_text().splitlines() if (out / "steps.jsonl").exists() else []:
        s = json.loads(line)
        print(f"| {s['step']} | {s['rc']} | {s['seconds']} |")


if __name__ == "__main__":
    main()
