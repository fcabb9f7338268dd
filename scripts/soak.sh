#!/usr/bin/env bash
# A long run with its resources watched: `glam eval` of COUNT episodes (default 1000) while the
# process's resident memory, open files and threads are sampled every INTERVAL seconds. Writes
# OUT/samples.csv and OUT/soak.json (peak, and the slope over the second half of the run by least
# squares, per hour and per 100 episodes). With BACKEND=gpu it also reports what the device made
# (the eval's gpu_resources.csv): in the second half of the run nothing new should be made.
#
#   scripts/soak.sh [OUT] [COUNT]   (defaults: runs/soak, 1000; AGENT=glam WORKERS=2 INTERVAL=5 BACKEND=cpu)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/soak}
COUNT=${2:-1000}
mkdir -p "$OUT"
cargo build --release --quiet
target/release/glam eval --agent "${AGENT:-glam}" --split val --count "$COUNT" --seed 4242 \
  --workers "${WORKERS:-2}" --backend "${BACKEND:-cpu}" --pictures 0 --out "$OUT/eval" > "$OUT/eval.log" 2>&1 &
PID=$!
echo "seconds,rss_kib,open_files,threads" > "$OUT/samples.csv"
START=$(date +%s)
while kill -0 "$PID" 2>/dev/null; do
  RSS=$(awk '/VmRSS/ {print $2}' /proc/$PID/status 2>/dev/null || echo "")
  THREADS=$(awk '/Threads/ {print $2}' /proc/$PID/status 2>/dev/null || echo "")
  FDS=$(ls /proc/$PID/fd 2>/dev/null | wc -l)
  [ -n "$RSS" ] && echo "$(( $(date +%s) - START )),$RSS,$FDS,$THREADS" >> "$OUT/samples.csv"
  sleep "${INTERVAL:-5}"
done
wait "$PID"
python3 - "$OUT" "$COUNT" "${AGENT:-glam}" <<'PY'
import csv, json, os, sys
out, count, agent = sys.argv[1], int(sys.argv[2]), sys.argv[3]
rows = [r for r in csv.DictReader(open(f"{out}/samples.csv"))]
t = [float(r["seconds"]) for r in rows]
def slope(ys):
    h = len(ys) // 2
    xs, ys = t[h:], ys[h:]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    den = sum((x - mx) ** 2 for x in xs) or 1.0
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / den
rss = [float(r["rss_kib"]) / 1024 for r in rows]
fds = [float(r["open_files"]) for r in rows]
threads = [float(r["threads"]) for r in rows]
secs = t[-1] if t else 0.0
res = {"episodes": count, "seconds": secs, "samples": len(rows),
       "rss_mib": {"peak": max(rss), "first": rss[0], "last": rss[-1],
                   "slope_mib_per_hour_second_half": slope(rss) * 3600,
                   "slope_mib_per_100_episodes_second_half": slope(rss) * secs / count * 100},
       "open_files": {"peak": max(fds), "last": fds[-1], "slope_per_hour_second_half": slope(fds) * 3600},
       "threads": {"peak": max(threads), "last": threads[-1]}}
gpu = f"{out}/eval/{agent}/gpu_resources.csv"
if os.path.exists(gpu):
    g = [r for r in csv.DictReader(open(gpu))]
    half, last = g[len(g) // 2 - 1], g[-1]
    res["gpu"] = {k: {"at_half": int(half[k]), "last": int(last[k]),
                      "made_in_second_half": int(last[k]) - int(half[k])}
                  for k in ["buffers_created", "bytes_created", "bind_groups_created"]}
    res["gpu"]["bind_groups_cached_peak"] = max(int(r["bind_groups_cached"]) for r in g)
json.dump(res, open(f"{out}/soak.json", "w"), indent=2)
print(json.dumps(res, indent=2))
PY
