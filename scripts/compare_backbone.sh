#!/usr/bin/env bash
# Backbone forward, this engine against transformers, on the same config, length and threads, one
# after the other on this machine. Needs the Python packages of scripts/requirements.txt.
#   scripts/compare_backbone.sh [config.json] [T] [runs]     (PYTHON=... to pick the interpreter)
set -euo pipefail
cd "$(dirname "$0")/.."
config=${1:-models/qwen3_5-0.8b/config.json}
seq=${2:-1024}
runs=${3:-5}
threads=$(nproc)
out=${OUT_DIR:-target/compare}
mkdir -p "$out"
GLAM_BENCH_CONFIG=$config GLAM_BENCH_T=$seq GLAM_BENCH_RUNS=$runs GLAM_BENCH_JSON=$out/glam.json \
  RAYON_NUM_THREADS=$threads cargo bench --bench backbone
"${PYTHON:-python3}" scripts/bench_transformers.py --config "$config" --seq "$seq" --threads "$threads" \
  --runs "$runs" --json "$out/transformers.json"
"${PYTHON:-python3}" - "$out" <<'PY'
import json, sys
g = json.load(open(f"{sys.argv[1]}/glam.json"))
t = json.load(open(f"{sys.argv[1]}/transformers.json"))
print("| engine | forward (median) | tokens/s |")
print("|---|---|---|")
print(f"| glam ({g['weights']} weights) | {g['forward_s_median']:.2f} s | {g['tokens_per_s']:.1f} |")
print(f"| transformers {t['transformers']}, torch {t['torch']} | {t['forward_s_median']:.2f} s | {t['tokens_per_s']:.1f} |")
print(f"speed-up over transformers: {t['forward_s_median'] / g['forward_s_median']:.2f}x; "
      f"glam at {100 * g['fraction_of_ceiling']:.0f}% of the GEMM ceiling ({g['gemm_ceiling_gflops']:.0f} GFLOP/s)")
PY
