"""Plots the fuzzer's coverage over time: edges against seconds, one panel per target, from the
coverage.csv that each run of fuzz/main.rs writes.

    python scripts/plot_fuzz.py DIR   (reads DIR/<target>/coverage.csv, writes DIR/coverage.png;
                                       needs matplotlib)

It also prints, per target, the edges found in the second half and in the last quarter of the
run, and the time from the last new edge to the end.
"""

import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    root = sys.argv[1]
    runs = []
    for name in sorted(os.listdir(root)):
        path = os.path.join(root, name, "coverage.csv")
        if os.path.exists(path):
            rows = list(csv.DictReader(open(path)))
            runs.append((name, [float(r["seconds"]) for r in rows], [int(r["edges"]) for r in rows]))
    if not runs:
        sys.exit(f"{root}: no <target>/coverage.csv")
    cols = min(3, len(runs))
    rows_n = (len(runs) + cols - 1) // cols
    fig, axes = plt.subplots(rows_n, cols, figsize=(4.2 * cols, 3.2 * rows_n), squeeze=False)
    print("| target | seconds | edges: start, end | new in the second half | in the last quarter "
          "| quiet at the end |")
    print("|---|---|---|---|---|---|")
    for ax, (name, t, edges) in zip(axes.flat, runs):
        end = t[-1]

        def by(when):
            return [e for s, e in zip(t, edges) if s <= when][-1]

        # The last row is the end of the run, not a new edge.
        last_new = t[-2] if len(t) > 1 else 0.0
        print(f"| {name} | {end:.0f} | {edges[0]}, {edges[-1]} | {edges[-1] - by(end / 2)} | "
              f"{edges[-1] - by(0.75 * end)} | {end - last_new:.0f} s |")
        ax.step([s / 60 for s in t], edges, where="post")
        ax.set_title(name)
        ax.set_xlabel("minutes")
        ax.set_ylabel("edges")
    for ax in list(axes.flat)[len(runs):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(os.path.join(root, "coverage.png"), dpi=110)


if __name__ == "__main__":
    main()
