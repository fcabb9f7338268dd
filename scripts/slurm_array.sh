#!/usr/bin/env bash
# A glam command as a Slurm job array: array task i of n runs the i-th of n parts of the work
# (`--shard i/n`). eval: its episodes into OUT/shards/i, resuming what an earlier try finished,
# merged into the one-machine files in OUT; record: its episodes' recordings into OUT, resuming;
# slice: its recordings' samples into the part OUT.parts/i, packed into OUT's shards and
# manifest by the merge (README, "On a cluster"; docs/cluster.md).
#
#   job=$(sbatch --parsable --array=0-15 --cpus-per-task=16 scripts/slurm_array.sh eval OUT -- OPTIONS...)
#   sbatch --dependency=afterok:$job --wrap "glam eval OPTIONS... --merge OUT/shards/* --out OUT"
#   job=$(sbatch --parsable --array=0-15 --cpus-per-task=16 scripts/slurm_array.sh slice OUT -- OPTIONS...)
#   sbatch --dependency=afterok:$job --wrap "glam slice OPTIONS... --merge OUT.parts/* --out OUT"
#
# OPTIONS are the command's (--agent, --model, --episodes, --recordings, ...) without --out,
# --workers and --resume; paths in them must be visible from every node. GLAM: the glam binary
# (default: `glam` on PATH).
#SBATCH --job-name=glam
set -euo pipefail
usage="usage: slurm_array.sh eval|record|slice OUT -- OPTIONS..."
command=${1:?$usage}
out=${2:?$usage}
out=${out%/}  # OUT.parts beside OUT, never inside it
shift 2
[ "${1:-}" = -- ] && shift
i=${SLURM_ARRAY_TASK_ID:?not an array task: submit with sbatch --array}
n=${SLURM_ARRAY_TASK_COUNT:-$((SLURM_ARRAY_TASK_MAX - SLURM_ARRAY_TASK_MIN + 1))}
cpus=${SLURM_CPUS_PER_TASK:-1}
glam=("${GLAM:-glam}" --threads "$cpus")
case $command in
  eval) exec "${glam[@]}" eval "$@" --shard "$i/$n" --workers "$cpus" --resume --out "$out/shards/$i" ;;
  record) exec "${glam[@]}" record "$@" --shard "$i/$n" --resume --out "$out" ;;
  slice) exec "${glam[@]}" slice "$@" --shard "$i/$n" --out "$out.parts/$i" ;;
  *) echo "$usage" >&2; exit 2 ;;
esac
