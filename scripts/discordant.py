#!/usr/bin/env python3
"""Where two agents' episodes part ways: of the episodes only one agent succeeds in, how the other
failed (it goal never in sight, so exploration failed; or it saw the goal and then timed out or
stopped wrongly), and, where both saw the goal, how far each walked before it first did (the part
of an episode the exploration policy decides).

    scripts/discordant.py RUN_A RUN_B [--out FILE.md]

RUN_A and RUN_B are agent folders of `glam eval` (each with episodes.jsonl), run on the same
episodes. Prints a markdown report (and writes it to --out)."""
import argparse
import json
import statistics
from pathlib import Path


def load(run: Path) -> dict:
    with open(run / "episodes.jsonl") as fh:
        return {r["episode"]: r for r in map(json.loads, fh)}


def failure(r: dict) -> str:
    if r["path_to_first_target"] is None:
        return "goal never in sight"
    if r["false_stop"]:
        return "in sight, then stopped wrongly"
    if r["timeout"]:
        return "in sight, then timed out"
    return "in sight, then other"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    a, b = load(args.a), load(args.b)
    common = [e for e in a if e in b]
    if not common:
        raise SystemExit(f"{args.a} and {args.b} share no episode")
    na, nb = args.a.name, args.b.name
    only = {na: [e for e in common if a[e]["success"] and not b[e]["success"]],
            nb: [e for e in common if b[e]["success"] and not a[e]["success"]]}
    both = sum(a[e]["success"] and b[e]["success"] for e in common)
    lines = [f"# {na} against {nb} on {len(common)} common episodes", "",
             f"Both succeed on {both}, only {na} on {len(only[na])}, only {nb} on {len(only[nb])}.", "",
             "| the episodes only this one succeeds in | the other: goal never in sight | in sight, then timed out | in sight, then stopped wrongly | in sight, then other |",
             "|---|---|---|---|---|"]
    for winner, loser in ((na, b), (nb, a)):
        kinds = [failure(loser[e]) for e in only[winner]]
        counts = [kinds.count(k) for k in ("goal never in sight", "in sight, then timed out",
                                             "in sight, then stopped wrongly", "in sight, then other")]
        lines.append(f"| only {winner} ({len(kinds)}) | " + " | ".join(map(str, counts)) + " |")
    seen = [e for e in common if a[e]["path_to_first_target"] is not None and b[e]["path_to_first_target"] is not None]
    diffs = [a[e]["path_to_first_target"] - b[e]["path_to_first_target"] for e in seen]
    never = {n: sum(r[e]["path_to_first_target"] is None for e in common) for n, r in ((na, a), (nb, b))}
    lines += ["",
              f"Episodes in which no goal instance ever came into line of sight: {na} {never[na]}, {nb} {never[nb]}.",
              f"Where both had it in sight ({len(seen)} episodes), the path walked until it first was: "
              f"{na} median {statistics.median(a[e]['path_to_first_target'] for e in seen):.2f} m, "
              f"{nb} median {statistics.median(b[e]['path_to_first_target'] for e in seen):.2f} m; "
              f"{na} minus {nb}: median {statistics.median(diffs):+.2f} m, "
              f"{na} shorter in {sum(d < 0 for d in diffs)}, longer in {sum(d > 0 for d in diffs)}, equal in {sum(d == 0 for d in diffs)}.",
              "", "| episode | goal | winner | loser's failure | d0 (m) | winner's path until the goal was in sight (m) | loser's (m) |",
              "|---|---|---|---|---|---|---|"]
    for winner, w, l in ((na, a, b), (nb, b, a)):
        for e in only[winner]:
            fmt = lambda v: "-" if v is None else f"{v:.2f}"
            lines.append(f"| {e} | {w[e]['goal']} | {winner} | {failure(l[e])} | {w[e]['geodesic_distance']:.1f} | "
                         f"{fmt(w[e]['path_to_first_target'])} | {fmt(l[e]['path_to_first_target'])} |")
    for name, runs in ((na, a), (nb, b)):
        ds = [r["decisions"] for r in runs.values() if r.get("decisions")]
        if not ds:
            continue
        made, other = sum(d["made"] for d in ds), sum(d["not_nearest"] for d in ds)
        nearer, farther = sum(d["nearer_goal"] for d in ds), sum(d["farther_from_goal"] for d in ds)
        extra = [d["mean_extra_to_goal_m"] for d in ds if d["mean_extra_to_goal_m"] is not None]
        lines += ["", f"{name}'s choices ({len(ds)} episodes): {made} among reachable frontiers, {other} "
                  f"({other / max(made, 1):.0%}) not the nearest one; of those, {nearer} geodesically nearer the goal "
                  f"than the nearest frontier and {farther} farther; per episode, the mean of chosen minus nearest "
                  f"has median {statistics.median(extra):+.2f} m over the {len(extra)} episodes with any."
                  if extra else f"{name}'s choices: {made}, all the nearest frontier."]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
