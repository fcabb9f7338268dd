#!/usr/bin/env bash
# `glam eval` as a Slurm job array: array task i of n runs the i-th of n parts of the episodes
# (`--shard i/n`) into OUT/shards/i, resuming what an earlier try of it finished; one merge then
# writes the files a one-machine run writes into OUT (README, "On a cluster").
#
#   job=$(sbatch --parsable --array=0-15 --cpus-per-task=16 scripts/slurm_eval.sh OUT -- EVAL_OPTIONS...)
#   sbatch --dependency=afterok:$job --wrap "glam eval EVAL_OPTIONS... --merge OUT/shards/* --out OUT"
#
# EVAL_OPTIONS are glam eval's (--agent, --model, --episodes, ...) without --out and --workers;
# paths in them must be visible from every node. GLAM: the glam binary (default: `glam` on PATH).
#SBATCH --job-name=glam-eval
set -euo pipefail
out=${1:?usage: slurm_eval.sh OUT -- EVAL_OPTIONS...}
shift
[ "${1:-}" = -- ] && shift
i=${SLURM_ARRAY_TASK_ID:?not an array task: submit with sbatch --array}
n=${SLURM_ARRAY_TASK_COUNT:-$((SLURM_ARRAY_TASK_MAX - SLURM_ARRAY_TASK_MIN + 1))}
cpus=${SLURM_CPUS_PER_TASK:-1}
exec "${GLAM:-glam}" --threads "$cpus" eval "$@" --shard "$i/$n" --workers "$cpus" --resume \
  --out "$out/shards/$i"
