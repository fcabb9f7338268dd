#!/usr/bin/env bash
# Backbone forward, this engine against transformers, on the same config, length and threads, one
# after the other on this machine: both in f32 and in bf16 (the engine's bf16 products, on f32
# weights packed once), and PyTorch's GEMM at the MLP's shape in f32 and bf16 next to the
# engine's f32 GEMM ceiling. Needs the Python packages of scripts/requirements.txt.
#   scripts/compare_backbone.sh [config.json] [T] [runs]     (PYTHON=... to pick the interpreter)
set -euo pipefail
cd "$(dirname "$0")/.."
config=${1:-models/qwen3_5-0.8b/config.json}
seq=${2:-1024}
runs=${3:-5}
threads=$(nproc)
out=${OUT_DIR:-target/compare}
py=${PYTHON:-python3}
mkdir -p "$out"
for precision in f32 bf16; do
  GLAM_BENCH_CONFIG=$config GLAM_BENCH_T=$seq GLAM_BENCH_RUNS=$runs GLAM_BENCH_PRECISION=$precision \
    GLAM_BENCH_JSON=$out/glam-$precision.json RAYON_NUM_THREADS=$threads cargo bench --bench backbone
done
for dtype in float32 bfloat16; do
  "$py" scripts/bench_transformers.py --config "$config" --seq "$seq" --threads "$threads" --dtype $dtype \
    --runs "$runs" --json "$out/transformers-$dtype.json"
done
"$py" scripts/gemm_ceiling.py --config "$config" --tokens "$seq" --device cpu --threads "$threads" \
  --runs "$runs" --json "$out/torch-gemm.json"
"$py" - "$out" <<'PY'
import json, sys
d = sys.argv[1]
g = {p: json.load(open(f"{d}/glam-{p}.json")) for p in ["f32", "bf16"]}
t = {p: json.load(open(f"{d}/transformers-{p}.json")) for p in ["float32", "bfloat16"]}
gemm = json.load(open(f"{d}/torch-gemm.json"))["figures"][0]  # [T, hidden] x [hidden, intermediate]
print("| engine | products | forward (median) | tokens/s |")
print("|---|---|---|---|")
for p, r in g.items():
    print(f"| glam ({r['weights']} weights) | {p} | {r['forward_s_median']:.2f} s | {r['tokens_per_s']:.1f} |")
for p, r in t.items():
    print(f"| transformers {r['transformers']}, torch {r['torch']} | {p} | {r['forward_s_median']:.2f} s | {r['tokens_per_s']:.1f} |")
print(f"glam f32 against transformers f32: {t['float32']['forward_s_median'] / g['f32']['forward_s_median']:.2f}x; "
      f"glam bf16 against transformers bf16: {t['bfloat16']['forward_s_median'] / g['bf16']['forward_s_median']:.2f}x")
torch_gemm = {r["dtype"]: 1e3 * r["tflops"] for r in json.load(open(f"{d}/torch-gemm.json"))["figures"]
              if (r["m"], r["n"], r["k"]) == (gemm["m"], gemm["n"], gemm["k"])}
print(f"GEMM [{gemm['m']}, {gemm['k']}] x [{gemm['k']}, {gemm['n']}]: glam f32 {g['f32']['gemm_ceiling_gflops']:.0f} GFLOP/s "
      f"(its bf16 products run on this f32 GEMM); torch f32 {torch_gemm['float32']:.0f}, bf16 {torch_gemm['bfloat16']:.0f} GFLOP/s")
PY
