"""What a `glam eval` or `glam slice` run wrote, without what may differ: what two runs of the
same work must share (the tests of glam.cluster and of the Slurm array against one machine's
run)."""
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


def slice_files(out: Path) -> dict:
    """Every file under a slice's folder, bytes, but the manifest's shard paths relative to it."""
    files = {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    manifest = json.loads(files.pop("manifest.json"))
    for split in manifest["splits"].values():
        split["shards"] = [str(Path(s).relative_to(out)) for s in split["shards"]]
    files["manifest.json"] = manifest
    return files
