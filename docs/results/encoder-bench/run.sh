#!/usr/bin/env bash
# The encoder's feature step (four 224 x 224 views: image embeddings and dense patch features) on
# this CPU, the engine and transformers f32 in one run, one after the other on an idle machine.
# PY: a Python with torch and transformers (scripts/requirements.txt).
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT=docs/results/encoder-bench
PY=${PY:-python3}
for m in siglip2-base-patch16-224 clip-vit-base-patch32; do
  cfg=models/$m/config.json
  target/release/glam bench --encoder "$cfg" --random-weights --backend cpu --runs 10 --json "$OUT/$m.engine.json"
  "$PY" scripts/bench_transformers.py --config "$cfg" --images 4 --threads 2 --runs 10 --json "$OUT/$m.transformers.json"
done
