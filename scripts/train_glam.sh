#!/usr/bin/env bash
# From nothing to a trained GLaM: simulator episodes, expert recordings, samples, s_x and s_y
# from the training split, the waypoint coder, the world model, a model directory.
#
#   scripts/train_glam.sh [WORK] [OUT]          (defaults: runs/train, models/glam-tiny)
#   HOMES=hard TRAIN_EPISODES=940 VAL_EPISODES=100 QUERIES=unseen STEPS=4000 MAP_LOSS=standardised \
#     LAMBDA_V=1 HIDDEN=128 LAYERS=4 MAX_MINUTES=150 PYTHON=python3 scripts/train_glam.sh
#
# HOMES: the episodes' homes, easy or hard (`glam sim episodes --homes`).
# QUERIES: which future tokens a sample asks about (`glam slice --queries`); SLICE_ARGS: more
#   `glam slice` flags (for example "--query-target best --query-radius 1.5 --place-spacing 2").
# TOKENS: v1 (the N nearest token voxels) or v2 (the multi-resolution cut of the whole map, with
#   N, H, LEVELS and LAYOUT: defaults 256, 2, 6, full; docs/glam-model.md).
# MAP_LOSS, LAMBDA_V: how the map term is measured and weighed (python/glam_ref/train.py).
# Q: queries per horizon step (default: models/glam-tiny's 16); QUERY_SUBSET: how many of them
#   a training step reads per horizon step (train_glam.py --query-subset, default 4).
# HIDDEN, LAYERS: the backbone's width and depth (default: models/glam-tiny's).
# LEARNER_MODEL=DIR: also run GLaM Nav with that model on the first LEARNER_EPISODES training
#   episodes, label its states with the expert's walks (`glam record --relabel`), slice them as
#   a data set of their own (WORK/learner-samples) and train on both. LEARNER_AGENT=retrieval
#   (or another `glam eval --agent` that needs no model) runs that agent instead: a search's
#   states, where GLaM Nav asks (docs/results/lattice-queries).
#
# Every stage resumes: episodes are regenerated (deterministic), recordings already made are
# kept (`glam record --resume`), a finished slicing (its manifest) is kept, and training
# continues from its last checkpoint. The architecture's tokenizer and glam.json come from
# models/glam-tiny. Needs scripts/requirements.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
WORK=${1:-runs/train}
OUT=${2:-models/glam-tiny}
PYTHON=${PYTHON:-python3}
GLAM=target/release/glam
cargo build --release --quiet
mkdir -p "$WORK/base"
# The architecture: the backbone's config, GLaM's sizes and the tokenizer (no weights: slicing
# and recording take sizes only, and training starts from random ones).
for f in config.json glam.json tokenizer.json; do cp models/glam-tiny/$f "$WORK/base/"; done
if [ "${TOKENS:-v1}" = v2 ]; then
  # Map tokens version 2 (docs/glam-model.md): the multi-resolution cut of the whole map.
  "$PYTHON" - "$WORK/base/glam.json" "${N:-256}" "${H:-2}" "${LEVELS:-6}" "${LAYOUT:-full}" <<'EOF'
import json, sys
path, n, h, levels, layout = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
cfg = json.load(open(path))
cfg.update(token_order_version=2, levels=levels, n=n, h=h, history_layout=layout, max_abs_coord=512)
open(path, "w").write(json.dumps(cfg, indent=2) + "\n")
EOF
fi
if [ -n "${Q:-}" ]; then
  # Queries per horizon step (a lattice of places around the frontiers takes more than 16).
  "$PYTHON" -c "import json,sys; p=sys.argv[1]; c=json.load(open(p)); c['q']=int(sys.argv[2]); open(p,'w').write(json.dumps(c, indent=2)+'\n')" \
    "$WORK/base/glam.json" "$Q"
fi
"$GLAM" sim episodes --split train --homes "${HOMES:-hard}" --count "${TRAIN_EPISODES:-940}" --seed 0 --out "$WORK/episodes-train.json" > /dev/null
"$GLAM" sim episodes --split val --homes "${HOMES:-hard}" --count "${VAL_EPISODES:-100}" --seed 1 --out "$WORK/episodes-val.json" > /dev/null
for split in train val; do
  "$GLAM" record --episodes "$WORK/episodes-$split.json" --agent expert --model "$WORK/base" --out "$WORK/recordings" --resume
done

# slice RECORDINGS OUT: skipped when OUT holds a finished slicing.
slice() {
  local rec=$1 out=$2
  if [ -f "$out/manifest.json" ]; then
    echo "kept $out (its manifest is there)"
  else
    rm -rf "$out"
    "$GLAM" slice --recordings "$rec" --model "$WORK/base" --queries "${QUERIES:-unseen}" ${SLICE_ARGS:-} --out "$out"
  fi
}
slice "$WORK/recordings" "$WORK/samples"
# The waypoint scales of the training split, from the manifest (a kept slicing's too), into the
# fresh base copy.
"$PYTHON" - "$WORK/samples/manifest.json" "$WORK/base/glam.json" <<'EOF'
import json, sys
scales = json.load(open(sys.argv[1]))["waypoint_scales"]
cfg = json.load(open(sys.argv[2]))
cfg["s_x"], cfg["s_y"] = scales["s_x"], scales["s_y"]
open(sys.argv[2], "w").write(json.dumps(cfg, indent=2) + "\n")
EOF
extra=()
learner=${LEARNER_AGENT:-${LEARNER_MODEL:+glam}}
if [ -n "$learner" ]; then
  "$PYTHON" -c "import json,sys; s=json.load(open(sys.argv[1])); s['episodes']=s['episodes'][:int(sys.argv[3])]; json.dump(s, open(sys.argv[2],'w'))" \
    "$WORK/episodes-train.json" "$WORK/episodes-learner.json" "${LEARNER_EPISODES:-200}"
  # The agent's own model, or (for an agent without one) the architecture for the sizes.
  "$GLAM" record --episodes "$WORK/episodes-learner.json" --agent "$learner" --model "${LEARNER_MODEL:-$WORK/base}" \
    --relabel --out "$WORK/learner-recordings" --resume
  slice "$WORK/learner-recordings" "$WORK/learner-samples"
  extra=(--extra-samples "$WORK/learner-samples")
fi
size=()
[ -n "${HIDDEN:-}" ] && size+=(--hidden "$HIDDEN")
[ -n "${LAYERS:-}" ] && size+=(--layers "$LAYERS")
"$PYTHON" scripts/train_glam.py --base "$WORK/base" --samples "$WORK/samples" "${extra[@]}" --work "$WORK" \
  --out "$WORK/model" "${size[@]}" --steps "${STEPS:-4000}" --max-minutes "${MAX_MINUTES:-150}" \
  --map-loss "${MAP_LOSS:-standardised}" --lambda-v "${LAMBDA_V:-1}" --query-subset "${QUERY_SUBSET:-4}"
rm -rf "$OUT"
cp -r "$WORK/model" "$OUT"
# The model travels with how it was made.
mkdir -p "$OUT/training"
cp "$WORK/training.log" "$WORK/curves.png" "$WORK/history.json" "$WORK/predictor_eval.json" \
  "$WORK/samples/manifest.json" "$OUT/training/"
[ -n "$learner" ] && cp "$WORK/learner-samples/manifest.json" "$OUT/training/learner-manifest.json"
echo "trained model in $OUT; log, curves and held-out losses in $WORK"
