#!/usr/bin/env bash
# Runs targets one after another with coverage (scripts/fuzz_coverage.sh), each until its
# coverage reaches a plateau (QUIET seconds without a new edge) or its share of the time left
# before UNTIL runs out. A target that reaches its plateau early leaves its time to the ones
# after it, so list the slow-growing ones last. Each target's table row, log and coverage.csv
# go to OUT/<target>/ (the corpus to fuzz/corpus/<target>); scripts/plot_fuzz.py OUT draws them.
# Each target starts from its seeds alone, or with --resume from its seeds and the corpus that
# earlier runs kept in fuzz/corpus/<target>.
#
#   scripts/fuzz_plateau.sh [--resume] OUT UNTIL QUIET SEED TARGET...
#                                                  (UNTIL: anything `date -d` reads)
set -euo pipefail
cd "$(dirname "$0")/.."
start=(--fresh)
if [[ $1 == --resume ]]; then
    start=()
    shift
fi
out=$1 until=$(date -d "$2" +%s) quiet=$3 seed=$4
shift 4
mkdir -p "$out"
left=$#
for target in "$@"; do
    seconds=$(((until - $(date +%s)) / left))
    left=$((left - 1))
    if ((seconds < 60)); then
        echo "$target: under a minute left, not run" >&2
        continue
    fi
    echo "$(date +%T) $target: up to $seconds s, until $quiet s pass without a new edge" >&2
    mkdir -p "$out/$target"
    # One target's abort (the allocation guard) must not stop the others; its row is missing
    # then, and its input is in fuzz/out/<target>/current.
    scripts/fuzz_coverage.sh --seconds "$seconds" --quiet "$quiet" --seed "$seed" \
        --target "$target" "${start[@]}" >"$out/$target/table.md" 2>"$out/$target/log.txt" ||
        echo "$target: exit $?, see $out/$target/log.txt" >&2
    cp "fuzz/out/$target/coverage.csv" "$out/$target/"
done
