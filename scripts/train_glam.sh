#!/usr/bin/env bash
# From nothing to a trained GLaM: simulator episodes, expert recordings, samples, s_x and s_y
# from the training split, the waypoint coder, the world model, a model directory.
#
#   scripts/train_glam.sh [WORK] [OUT]          (defaults: runs/train, models/glam-tiny)
#   TRAIN_EPISODES=30 VAL_EPISODES=8 HOMES=easy EPOCHS=8 MAX_MINUTES=90 LAMBDA_V=100 PYTHON=python3 scripts/train_glam.sh
#
# HOMES: the episodes' homes, easy or hard (`glam sim episodes --homes`).
#
# LAMBDA_V: the map features of this simulator are unit vectors that differ little from one
# voxel to the next, so their MSE is about 1e-3 of the waypoint latents'; 100 lets both count.
#
# The architecture comes from models/glam-tiny (config.json, glam.json, tokenizer.json); the
# trained weights then replace that directory's (or OUT's). Needs scripts/requirements.txt.
# Recordings are deleted once sliced (about 3 MB per step); KEEP_RECORDINGS=1 keeps them.
set -euo pipefail
cd "$(dirname "$0")/.."
WORK=${1:-runs/train}
OUT=${2:-models/glam-tiny}
PYTHON=${PYTHON:-python3}
GLAM=target/release/glam
cargo build --release --quiet
mkdir -p "$WORK/base"
# The weights are copied only because `glam slice` loads a whole model (for its sizes and tokenizer).
for f in config.json glam.json tokenizer.json model.safetensors glam.safetensors; do cp models/glam-tiny/$f "$WORK/base/"; done
"$GLAM" sim episodes --split train --homes "${HOMES:-easy}" --count "${TRAIN_EPISODES:-30}" --seed 0 --out "$WORK/episodes-train.json"
"$GLAM" sim episodes --split val --homes "${HOMES:-easy}" --count "${VAL_EPISODES:-8}" --seed 1 --out "$WORK/episodes-val.json"
rm -rf "$WORK/recordings" "$WORK/samples"
for split in train val; do
  "$GLAM" record --episodes "$WORK/episodes-$split.json" --agent expert --model "$WORK/base" --out "$WORK/recordings"
done
"$GLAM" slice --recordings "$WORK/recordings" --model "$WORK/base" --out "$WORK/samples" --write-scales "$WORK/base"
[ "${KEEP_RECORDINGS:-0}" = 1 ] || rm -rf "$WORK/recordings"
"$PYTHON" scripts/train_glam.py --base "$WORK/base" --samples "$WORK/samples" --work "$WORK" --out "$WORK/model" \
  --epochs "${EPOCHS:-8}" --max-minutes "${MAX_MINUTES:-90}" --lambda-v "${LAMBDA_V:-100}"
rm -rf "$OUT"
cp -r "$WORK/model" "$OUT"
# The model travels with how it was made.
mkdir -p "$OUT/training"
cp "$WORK/training.log" "$WORK/curves.png" "$WORK/history.json" "$WORK/predictor_eval.json" \
  "$WORK/samples/manifest.json" "$OUT/training/"
echo "trained model in $OUT; log, curves and held-out losses in $WORK"
