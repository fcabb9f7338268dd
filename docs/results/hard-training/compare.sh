#!/usr/bin/env bash
# Map losses at one budget (1500 steps of batch 16, tiny size), the same data, seed and coder.
#   docs/results/hard-training/compare.sh [A] [B] [C]     (default: all three)
set -euo pipefail
cd "$(dirname "$0")/../../.."   # the repository root
PYTHON=${PYTHON:-python3}
run() {
  local name=$1; shift
  mkdir -p runs/hard/$name
  [ -f runs/hard/A/coder.pt ] && cp -n runs/hard/A/coder.pt runs/hard/$name/ || true
  "$PYTHON" scripts/train_glam.py --base runs/hard/base --samples runs/hard/samples --work runs/hard/$name \
    --out runs/hard/$name/model --steps 1500 --eval-every 500 --val-samples 2000 --max-minutes 600 "$@"
}
names=("$@"); [ $# -gt 0 ] || names=(A B C)
for name in "${names[@]}"; do
  case $name in
    A) run A --map-loss mse --lambda-v 100 ;;
    B) run B --map-loss standardised --lambda-v 1 ;;
    C) run C --map-loss cosine --lambda-v 1 ;;
    *) echo "compare.sh: no run $name (A, B or C)" >&2; exit 2 ;;
  esac
done
