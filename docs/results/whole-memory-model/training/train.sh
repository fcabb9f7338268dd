#!/usr/bin/env bash
# The whole-memory model (issue 45, item 7): scripts/train_glam.sh with these settings.
cd "$(git rev-parse --show-toplevel)"
TOKENS=v2 Q=128 QUERIES=frontier \
SLICE_ARGS="--query-target best --query-radius 1.5 --place-spacing 2 --place-reach 24 --reveal scene --zero-where-nothing --unit-targets --stride 4" \
LEARNER_AGENT=retrieval LEARNER_EPISODES=160 TRAIN_EPISODES=160 VAL_EPISODES=40 \
STEPS=8000 MAX_MINUTES=170 MAP_LOSS=standardised LAMBDA_V=1 QUERY_SUBSET=32 \
scripts/train_glam.sh runs/h45 runs/glam-whole
