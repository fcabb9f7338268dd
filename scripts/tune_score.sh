#!/usr/bin/env bash
# GLaM Nav's exploration score, one setting per run, on one episode set: the terms' weights are
# chosen here, on train homes, never on the episodes agents are compared on.
#
#   scripts/tune_score.sh MODEL EPISODES OUT WP,PATH,EVERY [WP,PATH,EVERY ...]
#
# WP is --waypoint-weight, PATH --path-weight (per metre), EVERY --history-every (steps). Each
# setting runs `glam eval --agent glam` (resumable) into OUT/wp-WP_path-PATH_every-EVERY, the
# nearest-frontier agent runs once into OUT/frontier, and OUT/table.md gathers their summaries.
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
python3 - "$out/table.md" "${runs[@]}" <<'EOF'
import json, sys
from pathlib import Path

rows = ["| run | episodes | success | SPL | false stops | timeouts | steps |", "|---|---|---|---|---|---|---|"]
for run in map(Path, sys.argv[2:]):
    s = json.loads((run / "summary.json").read_text())
    ci = lambda k: f"{s[k]:.3f} [{s[k + '_ci95'][0]:.3f}, {s[k + '_ci95'][1]:.3f}]"
    name = run.name if run.name == "frontier" else run.parent.name
    rows.append(f"| {name} | {s['episodes']} | {ci('success_rate')} | {ci('spl')} | "
                f"{s['false_stop_rate']:.3f} | {s['timeout_rate']:.3f} | {s['steps']:.1f} |")
Path(sys.argv[1]).write_text("\n".join(rows) + "\n")
print("\n".join(rows))
EOF
