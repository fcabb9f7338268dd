"""What a `glam eval` run wrote, without its timings: what two runs of the same episodes must
share (the tests of glam.cluster and of the Slurm array against one machine's run)."""
from __future__ import annotations

import json
from pathlib import Path


def untimed(value):
    """A result without its timings (every key naming milliseconds), recursively."""
    if isinstance(value, dict):
        return {k: untimed(v) for k, v in value.items() if "ms" not in k.split("_")}
    if isinstance(value, list):
        return [untimed(v) for v in value]
    return value


def eval_files(out: Path, agents: list[str]) -> dict:
    """Every agent's episodes, summary, settings and pictures' names, and the paired table."""
    paired = out / "paired.json"  # written where a run has two agents or more
    files = {"paired.json": untimed(json.loads(paired.read_text())) if paired.exists() else None}
    for a in agents:
        d = out / a
        files[f"{a}/episodes.jsonl"] = [untimed(json.loads(l)) for l in (d / "episodes.jsonl").read_text().splitlines()]
        files[f"{a}/summary.json"] = untimed(json.loads((d / "summary.json").read_text()))
        files[f"{a}/settings.json"] = json.loads((d / "settings.json").read_text())
        files[f"{a}/pictures"] = sorted(p.name for p in d.glob("*.png"))
    return files
