#!/usr/bin/env bash
# Ray's cost on one machine: the same 40 hard val episodes by `glam eval --workers 2` and by
# glam.cluster on a local Ray (2 CPUs, tasks of 1 CPU, chunks of 2 episodes), one after the other
# on an otherwise idle machine; wall times from the shell, the results compared field by field.
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
here=docs/results/cluster-throughput
py=${PYTHON:-target/python-venv/bin/python}
[ -f $here/episodes-40.json ] ||
  target/release/glam sim episodes --split val --homes hard --count 40 --seed 4040 --out $here/episodes-40.json
args=(--agent glam-map --model models/glam-whole --place-spacing 2 --place-reach 24 --query-radius 1.5
  --place-weight 0.015 --path-weight 0.02 --place-score expected --episodes $here/episodes-40.json
  --backend cpu --pictures 0)
rm -rf runs/throughput && mkdir -p runs/throughput
t0=$(date +%s.%N)
target/release/glam eval "${args[@]}" --workers 2 --out runs/throughput/one > runs/throughput/one.log 2>&1
t1=$(date +%s.%N)
"$py" -m glam.cluster eval --chunk-size 2 --cpus-per-task 1 -- "${args[@]}" --out runs/throughput/ray \
  > runs/throughput/ray.log 2>&1
t2=$(date +%s.%N)
"$py" - "$t0" "$t1" "$t2" <<'PY' | tee $here/throughput.json
import json, sys
sys.path.insert(0, "python/tests")
from eval_files import eval_files
t0, t1, t2 = map(float, sys.argv[1:])
one, ray = t1 - t0, t2 - t1
same = eval_files(__import__("pathlib").Path("runs/throughput/one"), ["glam-map"]) == eval_files(
    __import__("pathlib").Path("runs/throughput/ray"), ["glam-map"])
def median_ms(run):
    import statistics
    rows = [json.loads(l) for l in open(f"runs/throughput/{run}/glam-map/episodes.jsonl")]
    return round(statistics.median(r["ms_per_step"] for r in rows), 1)
print(json.dumps({"episodes": 40, "one_machine_median_ms_per_step": median_ms("one"),
                  "ray_median_ms_per_step": median_ms("ray"), "one_machine_s": round(one, 1), "ray_s": round(ray, 1),
                  "ray_over_one": round(ray / one, 3), "overhead_ms_per_episode": round(1000 * (ray - one) / 40),
                  "same_results_but_timings": same}, indent=2))
PY
