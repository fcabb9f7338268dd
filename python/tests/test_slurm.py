"""scripts/slurm_array.sh as a Slurm job array runs it (its array variables set here, the tasks
one after the other), merged by `glam eval --merge` or `glam slice --merge`: the files of one
machine's run, in every field but timings."""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

from run_files import eval_files, slice_files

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
        subprocess.run([ROOT / "scripts" / "slurm_array.sh", "eval", out, "--", *args], check=True, capture_output=True,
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


def test_a_sliced_job_array_and_its_merge_make_the_one_machine_shards(tmp_path):
    eps = tmp_path / "train.json"
    subprocess.run([BIN, "sim", "episodes", "--split", "train", "--count", "3", "--seed", "5", "--out", eps],
                   check=True, capture_output=True)
    rec = tmp_path / "recordings"
    subprocess.run([BIN, "record", "--episodes", eps, "--backend", "cpu", "--out", rec], check=True,
                   capture_output=True)
    args = ["--recordings", str(rec), "--shard-size", "16"]
    one = tmp_path / "one"
    subprocess.run([BIN, "slice", *args, "--out", one], check=True, capture_output=True)
    out = tmp_path / "array"
    for i in range(2):
        env = {**os.environ, "GLAM": str(BIN), "SLURM_ARRAY_TASK_ID": str(i), "SLURM_ARRAY_TASK_COUNT": "2"}
        subprocess.run([ROOT / "scripts" / "slurm_array.sh", "slice", out, "--", *args], check=True,
                       capture_output=True, env=env)
    parts = [tmp_path / "array.parts" / str(i) for i in range(2)]
    merge = [BIN, "slice", *args, "--merge"]
    subprocess.run([*merge, *reversed(parts), "--out", out], check=True, capture_output=True)
    assert slice_files(out) == slice_files(one)

    def refused(*argv) -> str:
        r = subprocess.run([*argv, "--out", tmp_path / "m"], capture_output=True, text=True)
        assert r.returncode != 0 and not (tmp_path / "m").exists(), r.stdout
        return r.stderr

    assert f"{parts[1]}: is part 1/2, but part 0/2 is missing" in refused(*merge, parts[1])
    assert f"{parts[0]}: is part 0/2 again" in refused(*merge, parts[0], parts[0], parts[1])
    assert "sliced with other settings than the merge's" in refused(BIN, "slice", *args, "--stride", "2", "--merge",
                                                                   *parts)
    # Other recordings: a folder without the last one, and the same files at other paths.
    fewer = tmp_path / "fewer"
    fewer.mkdir()
    names = sorted(p.name for p in rec.glob("*.mcap"))
    for name in names[:-1]:
        (fewer / name).symlink_to(rec / name)
    assert "a part of a run of 3 recordings, the merge's has 2" in refused(BIN, "slice", "--recordings", fewer,
                                                                           "--shard-size", "16", "--merge", *parts)
    (fewer / "zz.mcap").symlink_to(rec / names[-1])
    assert f"holds {rec / names[0]} where the merge's recordings have {fewer / names[0]}" in refused(
        BIN, "slice", "--recordings", fewer, "--shard-size", "16", "--merge", *parts)
    index = parts[1] / "part.json"
    whole = index.read_text()
    index.write_text(whole.replace('"part": [\n    1,\n    2\n  ]', '"part": [\n    2,\n    2\n  ]'))
    assert "is part 2/2: expected 0 <= i < n" in refused(*merge, *parts)
    index.unlink()
    assert "not a finished `glam slice --shard` part" in refused(*merge, *parts)
