"""Pools two agents' finished runs over several episode sets and pairs them on the pooled
episodes: success (exact two-sided McNemar) and SPL (paired bootstrap, 10,000 draws, seed 0),
as `glam compare` pairs one set.

    python3 scripts/pooled_compare.py A_RUN[,A_RUN...] B_RUN[,B_RUN...]

Each RUN is an `OUT/AGENT` folder of `glam eval` (its episodes.jsonl); the two lists must hold
the same episodes.
"""
import json
import random
import sys
from math import comb
from pathlib import Path


def episodes(runs):
    out = {}
    for run in runs.split(","):
        for line in (Path(run) / "episodes.jsonl").read_text().splitlines():
            if line.strip():
                e = json.loads(line)
                out[e["episode"]] = e
    return out


def main(a_runs, b_runs):
    a, b = episodes(a_runs), episodes(b_runs)
    if set(a) != set(b):
        sys.exit(f"the runs hold different episodes: {len(set(a) ^ set(b))} not in both")
    keys = sorted(a)
    only_a = sum(a[k]["success"] and not b[k]["success"] for k in keys)
    only_b = sum(b[k]["success"] and not a[k]["success"] for k in keys)
    n = only_a + only_b
    p = min(1.0, 2 * sum(comb(n, i) for i in range(min(only_a, only_b) + 1)) / 2**n) if n else 1.0
    d = [a[k]["spl"] - b[k]["spl"] for k in keys]
    rng = random.Random(0)
    boot = sorted(sum(rng.choice(d) for _ in d) / len(d) for _ in range(10000))
    mean = lambda m, x: sum(x[k][m] for k in keys) / len(keys)
    print(json.dumps({
        "episodes": len(keys),
        "success": [mean("success", a), mean("success", b)],
        "only_a": only_a, "only_b": only_b, "mcnemar_p": p,
        "spl": [mean("spl", a), mean("spl", b)],
        "spl_a_minus_b": [sum(d) / len(d), boot[250], boot[9749]],
    }, indent=2))


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
