#!/usr/bin/env bash
# Two map losses at one budget (1500 steps of batch 16, tiny size), the same data, seed and coder.
set -euo pipefail
cd "$(dirname "$0")/../../.."   # the repository root
run() {
  local name=$1; shift
  mkdir -p runs/hard/$name
  [ -f runs/hard/A/coder.pt ] && cp -n runs/hard/A/coder.pt runs/hard/$name/ || true
  python3 scripts/train_glam.py --base runs/hard/base --samples runs/hard/samples --work runs/hard/$name \
    --out runs/hard/$name/model --steps 1500 --eval-every 500 --val-samples 2000 --max-minutes 600 "$@"
}
run A --map-loss mse --lambda-v 100
run B --map-loss standardised --lambda-v 1
