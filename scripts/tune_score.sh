#!/usr/bin/env bash
# GLaM Nav's exploration score, one setting per run, on one episode set: the terms' weights are
# chosen here, on train homes, never on the episodes agents are compared on.
#
#   scripts/tune_score.sh MODEL EPISODES OUT WP,PATH,EVERY [WP,PATH,EVERY ...]
#
# WP is --waypoint-weight, PATH --path-weight (per metre), EVERY --history-every (steps). Each
# setting runs `glam eval --agent glam` (resumable) into OUT/wp-WP_path-PATH_every-EVERY, the
# nearest-frontier agent runs once into OUT/frontier, and `glam compare` pairs each setting with
# it (OUT/table.md, OUT/paired.json).
set -euo pipefail
[ $# -ge 4 ] || { sed -n 2,10p "$0"; exit 2; }
model=$1 episodes=$2 out=$3
shift 3
glam=${GLAM:-target/release/glam}
mkdir -p "$out"
"$glam" eval --agent frontier --episodes "$episodes" --backend cpu --workers 2 --pictures 0 \
  --resume --out "$out" > "$out/frontier.txt"
runs=("$out/frontier")
for setting in "$@"; do
  IFS=, read -r wp path every <<< "$setting"
  dir="$out/wp-${wp}_path-${path}_every-${every}"
  "$glam" eval --agent glam --model "$model" --episodes "$episodes" --backend cpu --workers 2 \
    --pictures 0 --resume --waypoint-weight "$wp" --path-weight "$path" --history-every "$every" \
    --out "$dir" > "$dir.txt"
  runs+=("$dir/glam")
done
"$glam" compare "${runs[@]}" --out "$out/paired.json" | tee "$out/table.md"
