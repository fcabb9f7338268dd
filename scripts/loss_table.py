#!/usr/bin/env python3
"""Per goal category, how the episodes of `glam eval` runs end: successes, false stops, and the
failures with a goal instance given up on (by its features or by its label votes), from the
`verification` field of each episode (`src/eval/mod.rs`). Reads RUN/episodes.jsonl, else
RUN/progress.jsonl, for each run named as LABEL=DIR; prints a markdown table and, with
--json, writes the same as JSON.

    scripts/loss_table.py before=runs/before/oracle after=runs/after/oracle --json table.json
"""
import argparse
import json
import pathlib
from collections import defaultdict


def episodes(run):
    d = pathlib.Path(run)
    for name in ("episodes.jsonl", "progress.jsonl"):
        if (d / name).exists():
            return [json.loads(l) for l in (d / name).read_text().splitlines() if l.strip()]
    raise SystemExit(f"{d}: neither episodes.jsonl nor progress.jsonl")


def outcome(e):
    v = e.get("verification")
    if v is None:
        raise SystemExit(f"episode {e['episode']}: no verification field (a run made before it was kept)")
    if e["success"]:
        return "success"
    if e["false_stop"]:
        return "false_stop"
    if v["goal_rejected_features"] > 0:
        return "lost_to_features"
    if v["goal_rejected_votes"] > 0:
        return "lost_to_votes"
    return "reached_not_stopped" if v["reached"] else "not_reached"


KINDS = ["success", "false_stop", "lost_to_features", "lost_to_votes", "reached_not_stopped", "not_reached"]


def table(label, eps):
    rows = defaultdict(lambda: defaultdict(int))
    landmarks = defaultdict(lambda: [0, 0, 0])
    for e in eps:
        for goal in (e["goal"], "all"):
            rows[goal][outcome(e)] += 1
            rows[goal]["episodes"] += 1
            v = e["verification"]
            lm = landmarks[goal]
            lm[0] += v["instances"]
            lm[1] += v["landmarks"]
            lm[2] = max(lm[2], v["most_on_one"])
    out = {}
    for goal in sorted(rows, key=lambda g: (g == "all", g)):
        r = rows[goal]
        n = r["episodes"]
        out[goal] = {"episodes": n, **{k: r[k] / n for k in KINDS},
                     "landmarks_per_object": landmarks[goal][1] / max(landmarks[goal][0], 1),
                     "most_on_one_object": landmarks[goal][2]}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="LABEL=DIR")
    ap.add_argument("--json")
    args = ap.parse_args()
    result = {}
    print("| run | goal | episodes | success | false stops | lost to features | lost to votes "
          "| reached, not stopped | not reached | landmarks per object | most on one |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for spec in args.runs:
        label, _, run = spec.partition("=")
        if not run:
            raise SystemExit(f"{spec}: expected LABEL=DIR")
        t = table(label, episodes(run))
        result[label] = t
        for goal, r in t.items():
            cells = " | ".join(f"{r[k]:.3f}" for k in KINDS)
            print(f"| {label} | {goal} | {r['episodes']} | {cells} | {r['landmarks_per_object']:.2f} "
                  f"| {r['most_on_one_object']} |")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
