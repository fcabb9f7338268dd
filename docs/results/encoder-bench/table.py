#!/usr/bin/env python3
"""The table of run.sh's figures: per model, each round's medians (ms per step of four views),
the engine's over transformers', and the median over the rounds."""
import json
import statistics
from pathlib import Path

HERE = Path(__file__).resolve().parent
print("| encoder | round | engine, ms | transformers f32, ms | engine / transformers |")
print("|---|---|---|---|---|")
for m in ["siglip2-base-patch16-224", "clip-vit-base-patch32"]:
    ratios, engines, torches = [], [], []
    for r in sorted(int(p.name.split(".")[-2]) for p in HERE.glob(f"{m}.engine.*.json")):
        e = json.loads((HERE / f"{m}.engine.{r}.json").read_text())["p50_ms"]
        t = json.loads((HERE / f"{m}.transformers.{r}.json").read_text())["step_ms_median"]
        engines.append(e), torches.append(t), ratios.append(e / t)
        print(f"| {m} | {r} | {e:.1f} | {t:.1f} | {e / t:.2f} |")
    print(f"| {m} | median | {statistics.median(engines):.1f} | {statistics.median(torches):.1f} | {statistics.median(ratios):.2f} |")
