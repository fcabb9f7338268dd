"""Plots a soak run of scripts/soak.sh: resident memory, open files and threads over time, and,
for a GPU run, what the device had created after each episode.

    python scripts/plot_soak.py OUT [AGENT] [FROM TO]   (writes OUT/soak.png; needs matplotlib)

With FROM and TO (minutes) it also prints the least-squares slope of resident memory (MiB per
hour) and its mean over that window.
"""

import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    out = sys.argv[1]
    agent = sys.argv[2] if len(sys.argv) > 2 else "glam"
    rows = list(csv.DictReader(open(f"{out}/samples.csv")))
    t = [float(r["seconds"]) / 60 for r in rows]
    if len(sys.argv) > 4:
        lo, hi = float(sys.argv[3]), float(sys.argv[4])
        w = [(x, float(r["rss_kib"]) / 1024) for x, r in zip(t, rows) if lo <= x < hi]
        mx, my = sum(x for x, _ in w) / len(w), sum(y for _, y in w) / len(w)
        slope = sum((x - mx) * (y - my) for x, y in w) / sum((x - mx) ** 2 for x, _ in w)
        print(f"minutes {lo:g} to {hi:g}: {slope * 60:+.1f} MiB/h, mean {my:.1f} MiB")
    gpu_path = f"{out}/eval/{agent}/gpu_resources.csv"
    gpu = list(csv.DictReader(open(gpu_path))) if os.path.exists(gpu_path) else []
    fig, axes = plt.subplots(1, 2 if gpu else 1, figsize=(12 if gpu else 7, 4), squeeze=False)
    ax = axes[0][0]
    ax.plot(t, [float(r["rss_kib"]) / 1024 for r in rows], label="resident memory (MiB)")
    ax.set_xlabel("minutes")
    ax.set_ylabel("MiB")
    ax.set_ylim(bottom=0)
    twin = ax.twinx()
    twin.plot(t, [int(r["open_files"]) for r in rows], "g--", label="open files")
    twin.plot(t, [int(r["threads"]) for r in rows], "r:", label="threads")
    twin.set_ylim(0, max(int(r["threads"]) for r in rows) * 2 + 1)
    ax.legend(loc="lower left")
    twin.legend(loc="lower right")
    ax.set_title("glam eval: the process")
    if gpu:
        ax = axes[0][1]
        episodes = [int(r["episodes"]) for r in gpu]
        for key, style in [("buffers_created", "-"), ("bind_groups_created", "--"),
                           ("bind_groups_cached", ":")]:
            ax.plot(episodes, [int(r[key]) for r in gpu], style, label=key.replace("_", " "))
        ax.set_xlabel("episodes done")
        ax.set_ylim(bottom=0)
        ax.legend()
        ax.set_title("the GPU: objects created so far")
    fig.tight_layout()
    fig.savefig(f"{out}/soak.png", dpi=100)
    print(f"{out}/soak.png")


if __name__ == "__main__":
    main()
