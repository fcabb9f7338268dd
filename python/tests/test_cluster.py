"""glam.cluster on a local Ray (`num_cpus=2`) against `glam eval --workers 2` of the release
binary on the same episodes: the same files in every field but timings, a worker killed mid-run,
a run resumed, a chunk that fails for good."""
from __future__ import annotations

import json
import os
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

import glam  # noqa: E402
import glam.cluster  # noqa: E402
from run_files import eval_files, slice_files  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("GLAM_BIN", ROOT / "target" / "release" / "glam"))
MODEL = ROOT / "models" / "glam-tiny"
AGENTS = ["glam", "frontier"]


def results(out: Path) -> dict:
    return eval_files(out, AGENTS)


def eval_args(episodes: Path) -> list[str]:
    return ["--agent", ",".join(AGENTS), "--model", str(MODEL), "--episodes", str(episodes), "--backend", "cpu",
            "--pictures", "1"]


@pytest.fixture(scope="module")
def episodes(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("episodes") / "episodes.json"
    subprocess.run([BIN, "sim", "episodes", "--count", "4", "--seed", "3", "--out", path], check=True,
                   capture_output=True)
    return path


@pytest.fixture(scope="module")
def one_machine(episodes, tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("one")
    subprocess.run([BIN, "eval", *eval_args(episodes), "--workers", "2", "--out", out], check=True,
                   capture_output=True)
    return results(out)


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, log_to_driver=False, include_dashboard=False)
    yield
    ray.shutdown()


def test_a_ray_run_writes_what_one_machine_writes(local_ray, episodes, one_machine, tmp_path):
    report = glam.cluster.eval([*eval_args(episodes), "--out", str(tmp_path)], chunk_size=1, cpus_per_task=1,
                               progress=False)
    assert (report.chunks, report.ran) == (4, 4)
    assert results(tmp_path) == one_machine
    assert sum(n.units for n in report.nodes.values()) == 4
    assert "| node | tasks | episodes |" in report.table()
    # Resumed after a chunk's results were lost: only that chunk runs again, and nothing changes.
    import shutil

    shutil.rmtree(tmp_path / "chunks" / "00002")
    again = glam.cluster.eval([*eval_args(episodes), "--out", str(tmp_path)], chunk_size=1, cpus_per_task=1,
                              resume=True, progress=False)
    assert again.ran == 1
    assert results(tmp_path) == one_machine


def test_a_chunk_that_fails_is_named_and_the_rest_kept(local_ray, episodes, one_machine, tmp_path):
    bad = tmp_path / "episodes.json"
    good = json.loads(episodes.read_text())
    broken = json.loads(episodes.read_text())
    broken["episodes"][3]["goal_instances"] = [99999]
    bad.write_text(json.dumps(broken))
    out = tmp_path / "out"
    with pytest.raises(glam.cluster.ClusterError) as err:
        glam.cluster.eval([*eval_args(bad), "--out", str(out)], chunk_size=1, cpus_per_task=1, progress=False)
    assert list(err.value.failed) == ["chunk 3 (episodes 3..3)"]
    assert "the scene has no instance 99999" in err.value.failed["chunk 3 (episodes 3..3)"]
    assert sorted(p.name for p in (out / "chunks").iterdir() if p.is_dir()) == ["00000", "00001", "00002"]
    assert not (out / "paired.json").exists()
    # The file mended in place: a resumed run runs the failed chunk only.
    bad.write_text(json.dumps(good))
    report = glam.cluster.eval([*eval_args(bad), "--out", str(out)], chunk_size=1, cpus_per_task=1, resume=True,
                               progress=False)
    assert report.ran == 1
    assert results(out) == one_machine


def test_a_killed_worker_is_retried_and_the_result_is_the_same(episodes, one_machine, tmp_path):
    # A separate driver process with its own local Ray; the test kills the first worker that
    # runs a chunk (Ray names its process after the task) while it runs.
    killed: list[int] = []

    def kill_one():
        deadline = time.time() + 120
        while time.time() < deadline and not killed:
            for pid in os.listdir("/proc"):
                if not pid.isdigit():
                    continue
                try:
                    title = Path(f"/proc/{pid}/cmdline").read_bytes()
                except OSError:
                    continue
                if title.startswith(b"ray::_run_chunk"):
                    time.sleep(1.0)  # mid-chunk, not at its start
                    os.kill(int(pid), signal.SIGKILL)
                    killed.append(int(pid))
                    return
            time.sleep(0.2)

    killer = threading.Thread(target=kill_one)
    killer.start()
    done = subprocess.run(
        [sys.executable, "-m", "glam.cluster", "eval", "--chunk-size", "2", "--cpus-per-task", "1", "--",
         *eval_args(episodes), "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600,
    )
    killer.join()
    assert done.returncode == 0, done.stderr[-3000:]
    assert killed, "no chunk's worker was seen to kill"
    assert results(tmp_path) == one_machine


def mcap_parts(path: Path) -> tuple[bytes, list[bytes]]:
    """A recording's data section, and its summary's records but the footer in sorted order (the
    summary's order of schemas and channels is a hash map's, different from one process to the
    next)."""
    raw = path.read_bytes()
    pos, end = 8, None
    summary = []
    while pos + 9 <= len(raw):
        op = raw[pos]
        (length,) = struct.unpack("<Q", raw[pos + 1:pos + 9])
        record = raw[pos:pos + 9 + length]
        if end is not None and op != 0x02:
            summary.append(record)
        if op == 0x0F:  # DataEnd
            end = pos + 9 + length
        pos += 9 + length
    assert end is not None, path
    return raw[:end], sorted(summary)


def test_recordings_slices_and_scores_over_ray_are_one_machines(local_ray, tmp_path):
    eps = tmp_path / "train.json"
    subprocess.run([BIN, "sim", "episodes", "--split", "train", "--count", "3", "--seed", "5", "--out", eps], check=True,
                   capture_output=True)
    one = tmp_path / "one"
    subprocess.run([BIN, "record", "--episodes", eps, "--backend", "cpu", "--model", MODEL, "--out", one], check=True,
                   capture_output=True)
    ray_out = tmp_path / "ray"
    report = glam.cluster.record(["--episodes", str(eps), "--backend", "cpu", "--model", str(MODEL), "--out",
                                  str(ray_out)], chunk_size=1, cpus_per_task=1, progress=False)
    assert report.ran == 3
    names = sorted(p.name for p in one.glob("*.mcap"))
    assert len(names) == 3 and names == sorted(p.name for p in ray_out.glob("*.mcap"))
    for name in names:
        assert mcap_parts(ray_out / name) == mcap_parts(one / name), name

    samples = tmp_path / "samples"
    subprocess.run([BIN, "slice", "--recordings", one, "--model", MODEL, "--shard-size", "16", "--out", samples],
                   check=True, capture_output=True)
    shards = sorted(samples.rglob("*.safetensors"))
    assert len(shards) >= 3, shards
    sliced = tmp_path / "ray-samples"
    report = glam.cluster.slice(["--recordings", str(one), "--model", str(MODEL), "--shard-size", "16", "--out",
                                 str(sliced)], chunk_size=1, cpus_per_task=1, progress=False)
    assert report.ran == 3 and sum(n.steps for n in report.nodes.values()) > 0
    assert slice_files(sliced) == slice_files(samples)
    assert not (tmp_path / "ray-samples.chunks").exists()
    scores = tmp_path / "one.csv"
    subprocess.run([BIN, "score", "--model", MODEL, "--samples", samples, "--backend", "cpu", "--out", scores],
                   check=True, capture_output=True)
    joined = tmp_path / "ray.csv"
    glam.cluster.score(["--model", str(MODEL), "--samples", str(samples), "--backend", "cpu", "--out", str(joined)],
                       chunk_size=2, cpus_per_task=1, progress=False)
    assert joined.read_text() == scores.read_text()

    # A shard cut short: its chunk fails by name, the others are kept, no file is joined.
    cut = shards[-1]
    cut.write_bytes(cut.read_bytes()[:100])
    bad = tmp_path / "bad.csv"
    with pytest.raises(glam.cluster.ClusterError) as err:
        glam.cluster.score(["--model", str(MODEL), "--samples", str(samples), "--backend", "cpu", "--out", str(bad)],
                           chunk_size=1, cpus_per_task=1, progress=False)
    last = len(shards) - 1
    assert list(err.value.failed) == [f"chunk {last} (shards {last}..{last})"]
    assert "1 of 1 shards could not be scored" in err.value.failed[f"chunk {last} (shards {last}..{last})"]
    assert not bad.exists() and len(list((tmp_path / "bad.csv.chunks").glob("0*"))) == last
