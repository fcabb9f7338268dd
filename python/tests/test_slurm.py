"""scripts/slurm_eval.sh as a Slurm job array runs it (its array variables set here, the tasks
one after the other), merged by `glam eval --merge`: the files of one `glam eval --workers 2`
run, in every field but timings."""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

from eval_files import eval_files

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("GLAM_BIN", ROOT / "target" / "release" / "glam"))


def test_a_job_array_and_its_merge_make_the_one_machine_files(tmp_path):
    agents = ["frontier", "retrieval"]
    args = ["--agent", ",".join(agents), "--count", "5", "--seed", "7", "--pictures", "1"]
    one = tmp_path / "one"
    subprocess.run([BIN, "eval", *args, "--workers", "2", "--out", one], check=True, capture_output=True)
    out = tmp_path / "array"
    for i in range(3):
        env = {**os.environ, "GLAM": str(BIN), "SLURM_ARRAY_TASK_ID": str(i), "SLURM_ARRAY_TASK_MIN": "0",
               "SLURM_ARRAY_TASK_MAX": "2", "SLURM_CPUS_PER_TASK": "1"}
        env.pop("SLURM_ARRAY_TASK_COUNT", None)
        subprocess.run([ROOT / "scripts" / "slurm_eval.sh", out, "--", *args], check=True, capture_output=True,
                       env=env)
    shards = sorted((out / "shards").iterdir())
    assert [len((s / "frontier" / "episodes.jsonl").read_text().splitlines()) for s in shards] == [1, 2, 2]
    subprocess.run([BIN, "eval", *args, "--merge", *shards, "--out", out], check=True, capture_output=True)
    assert eval_files(out, agents) == eval_files(one, agents)


def test_merge_refuses_parts_that_do_not_make_the_run(tmp_path):
    args = ["--agent", "frontier", "--count", "4"]
    for i in range(2):
        subprocess.run([BIN, "eval", *args, "--shard", f"{i}/2", "--out", tmp_path / f"p{i}"], check=True,
                       capture_output=True)
    missing = subprocess.run([BIN, "eval", *args, "--merge", tmp_path / "p0", "--out", tmp_path / "m"],
                             capture_output=True, text=True)
    assert missing.returncode != 0
    assert "2 of the 4 episodes are in none of the parts' frontier folders (the first: val-0-2)" in missing.stderr
    twice = subprocess.run([BIN, "eval", *args, "--merge", tmp_path / "p0", tmp_path / "p0", "--out",
                            tmp_path / "m"], capture_output=True, text=True)
    assert twice.returncode != 0 and "episode val-0-0 is in both" in twice.stderr, twice.stderr
    other = subprocess.run([BIN, "eval", *args, "--path-weight", "0.5", "--merge", tmp_path / "p0",
                            tmp_path / "p1", "--out", tmp_path / "m"], capture_output=True, text=True)
    assert other.returncode != 0 and "--merge with other settings than the run's" in other.stderr, other.stderr
