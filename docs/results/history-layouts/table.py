"""The two layouts' held-out figures side by side, from their training folders (run.sh's):
per checkpoint (history.json) and on every held-out sample at the end (predictor_eval.json).
Writes layouts.json and prints the tables; curves.png when matplotlib is there.

    python3 docs/results/history-layouts/table.py runs/h45-layout
"""
import json
import sys
from pathlib import Path

work = Path(sys.argv[1])
here = Path(__file__).parent
layouts = {"full": "full", "now-plus-local": "local"}
out = {}
for name, d in layouts.items():
    history = json.loads((work / d / "history.json").read_text())
    final = json.loads((work / d / "predictor_eval.json").read_text())
    out[name] = {"history": history, "map": final["map"], "waypoint": final["waypoint"],
                 "map_centred_cosine": final["map_centred_cosine"], "samples": final["samples"],
                 "settings": final["settings"]}
(here / "layouts.json").write_text(json.dumps(out, indent=1) + "\n")

print("| step | " + " | ".join(f"{n}: val map loss | {n}: val map MSE | {n}: s per 500 steps" for n in out) + " |")
print("|---|" + "---|---|---|" * len(out))
steps = [h["step"] for h in out["full"]["history"]]
for i, step in enumerate(steps):
    cells = []
    for n in out:
        h = out[n]["history"][i]
        cells += [f"{h['val']['map']:.4f}", f"{h['val']['map_mse']:.6f}", f"{h['seconds']:.0f}"]
    print(f"| {step} | " + " | ".join(cells) + " |")
print()
print("| layout | held-out samples | map MSE [95%] | minus the mean feature's | centred cosine | waypoint loss | constant waypoint's |")
print("|---|---|---|---|---|---|---|")
ci = lambda v, f: f"{v['mean']:{f}} [{v['ci95'][0]:{f}}, {v['ci95'][1]:{f}}]"
for n, r in out.items():
    m, w = r["map"], r["waypoint"]
    print(f"| {n} | {r['samples']} | {ci(m['glam'], '.6f')} | {ci(m['glam_minus_trivial'], '+.6f')} | "
          f"{r['map_centred_cosine']['mean']:.3f} | {w['glam']['mean']:.4f} | {w['trivial']['mean']:.4f} |")
try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    sys.exit(0)
fig, ax = plt.subplots(figsize=(6, 4))
for n, r in out.items():
    ax.plot([h["step"] for h in r["history"]], [h["val"]["map"] for h in r["history"]], marker="o", label=n)
ax.set_xlabel("step")
ax.set_ylabel("held-out map loss (standardised)")
ax.set_title("History layouts at equal cost (H = 2, N = 256)")
ax.legend()
fig.tight_layout()
fig.savefig(here / "curves.png", dpi=120)
