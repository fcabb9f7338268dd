#!/usr/bin/env bash
# The encoder's feature step (four 224 x 224 views: image embeddings and dense patch features) on
# this CPU, the engine and transformers f32 alternated in one run, ROUNDS times, on an otherwise
# idle machine; table.py gives the medians. PY: a Python with torch and transformers
# (scripts/requirements.txt).
set -euo pipefail
cd "$(dirname "$0")/../../.."
OUT=docs/results/encoder-bench
PY=${PY:-python3}
ROUNDS=${ROUNDS:-3}
rm -f "$OUT"/*.json
for r in $(seq 1 "$ROUNDS"); do
  for m in siglip2-base-patch16-224 clip-vit-base-patch32; do
    cfg=models/$m/config.json
    target/release/glam bench --encoder "$cfg" --random-weights --backend cpu --runs 10 --json "$OUT/$m.engine.$r.json"
    "$PY" scripts/bench_transformers.py --config "$cfg" --images 4 --threads 2 --runs 10 --json "$OUT/$m.transformers.$r.json"
  done
done
"$PY" "$OUT/table.py" > "$OUT/table.md"
cat "$OUT/table.md"
