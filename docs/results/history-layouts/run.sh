#!/usr/bin/env bash
# Issue 45, item 2: the history layouts at equal cost (H = 2 steps of N = 256 tokens each):
# `full` (both steps the whole map's cut, models/glam-whole's) against `now-plus-local` (the
# newest step's cut and the older step's 256 nearest token voxels). The same expert recordings
# (runs/h45: 160 hard train-home episodes, 40 held-out val-home ones), the same slice settings,
# the same training (steps, seed, batch, query subset) from scratch; held-out map loss compared.
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
W=runs/h45-layout
PY=/work/train-venv/bin/python
SLICE="--queries frontier --query-target best --query-radius 1.5 --place-spacing 2 --place-reach 24 --reveal scene --zero-where-nothing --unit-targets --stride 4"
if [ ! -f $W/samples-local/manifest.json ]; then
  date; echo slice now-plus-local
  nice -n 10 target/release/glam slice --recordings runs/h45/recordings --model $W/base-local $SLICE --out $W/samples-local
fi
# Trainings time themselves: on an idle machine only.
while pgrep -f "release/glam eval" >/dev/null; do sleep 20; done
for layout in full local; do
  base=$W/base-local; samples=$W/samples-local
  [ $layout = full ] && base=runs/h45/base && samples=runs/h45/samples
  [ -f $W/$layout/model/glam.json ] && continue
  date; echo train $layout
  $PY scripts/train_glam.py --base $base --samples $samples --work $W/$layout --out $W/$layout/model \
    --steps 2000 --eval-every 500 --max-minutes 40 --map-loss standardised --lambda-v 1 --query-subset 32 --seed 0
done
date; echo done
