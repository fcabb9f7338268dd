"""`glam eval`, `glam record`, `glam slice` and `glam score` over a Ray cluster: the work cut into
chunks (episodes, recordings, or sample shards), each chunk a Ray task that runs the engine's command on its part
(`--shard k/n`) on its node through the bindings (`glam.cli`), and the chunks' results joined
into exactly the files the one-machine command writes, so `glam compare`, `glam slice`, training
and every reader work unchanged.

    python -m glam.cluster eval --address auto --chunk-size 8 --cpus-per-task 4 -- \\
        --agent glam,retrieval --episodes episodes.json --out runs/eval
    python -m glam.cluster record -- --episodes train.json --out recordings/
    python -m glam.cluster slice -- --recordings recordings/ --model models/glam-hard --out samples/
    python -m glam.cluster score -- --samples samples/ --out scores.csv

    import glam.cluster
    report = glam.cluster.eval(["--agent", "frontier", "--count", "8", "--out", "runs/x"])

`address=None` starts a local Ray; `"auto"` joins a running cluster. The model folder, the
episode file and the samples are read on each worker's node at their absolute paths (the driver
resolves relative ones): a shared file system, the same files at the same paths on every node,
or a one-node cluster. Only the driver writes the output: the chunks' files come back through
Ray's object store and are kept under `OUT/chunks/` (`OUT.chunks/` for score's file and slice's
samples, which are deleted once packed into shards) until they are joined, so a run stopped and started again with `resume=True` runs only the chunks not yet
written.

A chunk is the unit of retry: a worker that dies mid-chunk (its process killed, its node lost)
is retried by Ray up to `retries` times, and a chunk's work is deterministic, so the joined
result is the uninterrupted run's. A chunk that fails for good (its command's error: a bad
episode, a bad file) is reported by its range and the message, the other chunks complete and are
kept, and nothing joined is written.
"""
from __future__ import annotations

import argparse
import json
import shutil
import socket
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

# The options the driver decides for every chunk, with the number of values each takes.
_DRIVER_OPTIONS = {"--out": 1, "--workers": 1, "--resume": 0, "--shard": 1, "--merge": 1}
# Options naming inputs that workers read: made absolute, a worker not running where the driver is.
_INPUTS = ("--model", "--episodes", "--samples", "--recordings")


class ClusterError(RuntimeError):
    """Chunks that failed for good: `failed` maps each chunk's range to its error."""

    def __init__(self, failed: dict[str, str], kept: Path):
        self.failed = failed
        lines = "\n".join(f"  {k}: {v}" for k, v in failed.items())
        super().__init__(
            f"{len(failed)} chunk(s) failed; the others are kept in {kept} "
            f"(resume=True runs only the failed ones):\n{lines}"
        )


@dataclass
class Node:
    host: str
    tasks: int = 0
    units: int = 0
    steps: int = 0
    seconds: float = 0.0


@dataclass
class Report:
    """What a cluster run did: where its results are, its chunks, and each node's share."""

    out: Path
    unit: str
    chunks: int
    ran: int
    seconds: float
    nodes: dict[str, Node] = field(default_factory=dict)

    def table(self) -> str:
        rows = [f"| node | tasks | {self.unit} | task seconds | steps | steps/s of a task |", "|---|---|---|---|---|---|"]
        for n in sorted(self.nodes.values(), key=lambda n: n.host):
            rate = f"{n.steps / n.seconds:.1f}" if n.steps and n.seconds > 0 else "-"
            rows.append(f"| {n.host} | {n.tasks} | {n.units} | {n.seconds:.1f} | {n.steps or '-'} | {rate} |")
        return "\n".join(rows)


def _split_args(args: list[str]) -> tuple[list[str], dict[str, str | bool]]:
    """The pass-through arguments and the driver's own options (see _DRIVER_OPTIONS)."""
    rest: list[str] = []
    own: dict[str, str | bool] = {}
    i = 0
    while i < len(args):
        key, eq, value = args[i].partition("=")
        if key in _DRIVER_OPTIONS:
            if _DRIVER_OPTIONS[key] == 0:
                own[key] = True
            elif eq:
                own[key] = value
            elif i + 1 < len(args):
                own[key] = args[i + 1]
                i += 1
            else:
                raise ValueError(f"{key}: expected a value")
        else:
            rest.append(args[i])
        i += 1
    if "--shard" in own or "--merge" in own:
        raise ValueError("--shard and --merge are the cluster's to set: leave them out")
    for i, a in enumerate(rest[:-1]):
        if a in _INPUTS and Path(rest[i + 1]).exists():
            rest[i + 1] = str(Path(rest[i + 1]).resolve())
    return rest, own


def _options(args: list[str], *names: str, **typed) -> argparse.Namespace:
    """The values of `names` (strings, None when absent) and of `typed` (`name=(type, default)`)
    among a command's arguments."""
    p = argparse.ArgumentParser(add_help=False)
    for name in names:
        p.add_argument(name)
    for name, (kind, default) in typed.items():
        p.add_argument("--" + name, type=kind, default=default)
    return p.parse_known_args(args)[0]


def _needed(value, key: str, what: str) -> str:
    """An option's value, or a ValueError naming the option."""
    if value is None:
        raise ValueError(f"{key}: expected {what}")
    return str(value)


def _bounds(k: int, n: int, total: int) -> tuple[int, int]:
    """Chunk k of n: items [a, b), as `--shard k/n` cuts them."""
    return k * total // n, (k + 1) * total // n


def _run_chunk(argv: list[str], out_name: str | None, threads: int) -> dict:
    """One chunk on this node: the command with `--out` in a scratch folder, its files read back."""
    import glam

    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="glam-chunk-") as tmp:
        out = Path(tmp) / out_name if out_name else Path(tmp)
        glam.cli(["--threads", str(threads), *argv, "--out", str(out)])
        files = {str(p.relative_to(tmp)): p.read_bytes() for p in sorted(Path(tmp).rglob("*")) if p.is_file()}
    return {"host": socket.gethostname(), "seconds": time.perf_counter() - start, "files": files}


@dataclass
class _Job:
    """One command cut into chunks: what each chunk runs and how the chunks' files are joined."""

    command: str
    rest: list[str]
    total: int  # episodes or shards
    unit: str
    chunk_size: int
    out: Path
    kept: Path  # the finished chunks' folders
    out_name: str | None = None  # the chunk's --out inside its scratch folder, when a file
    workers: bool = False  # the command takes --workers

    @property
    def n(self) -> int:
        return max(1, (self.total + self.chunk_size - 1) // self.chunk_size)

    def argv(self, k: int, threads: int) -> list[str]:
        extra = ["--workers", str(threads)] if self.workers else []
        return [self.command, *self.rest, "--shard", f"{k}/{self.n}", *extra]


def _write_chunk(folder: Path, result: dict) -> None:
    """A finished chunk's files under its folder, whole or not at all (a rename)."""
    tmp = folder.with_name(folder.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for name, data in result["files"].items():
        (tmp / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp / name).write_bytes(data)
    (tmp / "chunk.json").write_text(json.dumps({"host": result["host"], "seconds": result["seconds"]}) + "\n")
    shutil.rmtree(folder, ignore_errors=True)
    tmp.rename(folder)


def _steps(folder: Path) -> int:
    """Simulator steps a chunk holds: an eval's over its agents, a slice part's recordings'."""
    part = folder / "part.json"
    if part.exists():
        return sum(e.get("steps", 0) for e in json.loads(part.read_text())["entries"])
    return sum(json.loads(line)["steps"] for p in folder.glob("*/progress.jsonl") for line in p.read_text().splitlines())


class _Bar:
    """One line on stderr across the cluster: units done, their rate, the time left."""

    def __init__(self, total: int, done: int, unit: str, show: bool):
        self.total, self.done, self.unit, self.show = total, done, unit, show
        self.start, self.base = time.perf_counter(), done

    def add(self, n: int) -> None:
        self.done += n
        if not self.show:
            return
        elapsed = time.perf_counter() - self.start
        rate = (self.done - self.base) / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        filled = 30 * self.done // max(self.total, 1)
        sys.stderr.write(
            f"\r[{'#' * filled}{'.' * (30 - filled)}] {self.done}/{self.total} {self.unit}, "
            f"{rate:.2f}/s, {left / 60:.1f} min left  "
        )
        sys.stderr.flush()

    def close(self) -> None:
        if self.show:
            sys.stderr.write("\n")


def _run(job: _Job, *, address, cpus_per_task: int, resume: bool, retries: int, progress: bool) -> tuple[Report, list[Path]]:
    """Every chunk of `job` not yet kept, over Ray; the kept chunks' folders in order."""
    import ray

    if cpus_per_task < 1:
        raise ValueError("cpus_per_task: expected >= 1")
    plan = {"command": job.command, "args": job.rest, job.unit: job.total, "chunks": job.n}
    plan_path = job.kept / "plan.json"
    if resume and plan_path.exists():
        before = json.loads(plan_path.read_text())
        if before != plan:
            raise ValueError(f"{plan_path}: resume=True with another run's plan (theirs {before}, ours {plan})")
    else:
        shutil.rmtree(job.kept, ignore_errors=True)
    job.kept.mkdir(parents=True, exist_ok=True)
    plan_path.write_text(json.dumps(plan, indent=2) + "\n")
    folder = [job.kept / f"{k:05d}" for k in range(job.n)]
    todo = [k for k in range(job.n) if not folder[k].is_dir()]
    size = {k: (lambda a, b: b - a)(*_bounds(k, job.n, job.total)) for k in range(job.n)}

    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=False)
    task = ray.remote(num_cpus=cpus_per_task, max_retries=retries)(_run_chunk)
    start = time.perf_counter()
    bar = _Bar(job.total, job.total - sum(size[k] for k in todo), job.unit, progress)
    pending = {task.remote(job.argv(k, cpus_per_task), job.out_name, cpus_per_task): k for k in todo}
    failed: dict[str, str] = {}
    nodes: dict[str, Node] = {}
    while pending:
        [ref], _ = ray.wait(list(pending), num_returns=1)
        k = pending.pop(ref)
        a, b = _bounds(k, job.n, job.total)
        try:
            result = ray.get(ref)
        except Exception as e:  # the command's own error, or a worker lost past its retries
            cause = getattr(e, "cause", None) or e
            failed[f"chunk {k} ({job.unit} {a}..{b - 1})"] = " ".join(str(cause).split())
            continue
        _write_chunk(folder[k], result)
        node = nodes.setdefault(result["host"], Node(result["host"]))
        node.tasks += 1
        node.units += b - a
        node.steps += _steps(folder[k])
        node.seconds += result["seconds"]
        bar.add(b - a)
    bar.close()
    if failed:
        raise ClusterError(failed, job.kept)
    report = Report(out=job.out, unit=job.unit, chunks=job.n, ran=len(todo), seconds=time.perf_counter() - start,
                    nodes=nodes)
    return report, folder


def eval(args: list[str], *, address: str | None = None, chunk_size: int = 4, cpus_per_task: int = 2,
         resume: bool = False, retries: int = 3, progress: bool = True) -> Report:
    """`glam eval args` over Ray, its files in args' `--out` as one machine writes them.

    `chunk_size` episodes per task (every agent of the run on them), `cpus_per_task` the task's
    `num_cpus` and its engine's threads and `--workers`; `--resume` in `args` means
    `resume=True`."""
    import glam

    rest, own = _split_args(args)
    out = Path(str(own.get("--out", "runs/eval")))
    o = _options(rest, "--episodes", split=(str, "val"), count=(int, 4), seed=(int, 0), homes=(str, "easy"))
    sim = glam.Sim(episodes=o.episodes, split=o.split, count=o.count, seed=o.seed, homes=o.homes)
    job = _Job("eval", rest, len(sim), "episodes", _positive(chunk_size), out, out / "chunks", workers=True)
    report, folders = _run(job, address=address, cpus_per_task=cpus_per_task, resume=resume or bool(own.get("--resume")),
                           retries=retries, progress=progress)
    glam.cli(["eval", *rest, "--merge", *map(str, folders), "--out", str(out)])
    return report


def record(args: list[str], *, address: str | None = None, chunk_size: int = 4, cpus_per_task: int = 2,
           resume: bool = False, retries: int = 3, progress: bool = True) -> Report:
    """`glam record args` over Ray: one recording per episode in args' `--out`, as one machine
    writes them. `--resume` in `args` means `resume=True`."""
    rest, own = _split_args(args)
    out = Path(_needed(own.get("--out"), "--out", "the recordings' folder"))
    episodes = _needed(_options(rest, "--episodes").episodes, "--episodes", "an episode file")
    total = len(json.loads(Path(episodes).read_text())["episodes"])
    job = _Job("record", rest, total, "episodes", _positive(chunk_size), out, out / "chunks")
    report, folders = _run(job, address=address, cpus_per_task=cpus_per_task, resume=resume or bool(own.get("--resume")),
                           retries=retries, progress=progress)
    for f in folders:
        for p in f.glob("*.mcap"):
            p.replace(out / p.name)
    return report


def slice(args: list[str], *, address: str | None = None, chunk_size: int = 4, cpus_per_task: int = 2,
          resume: bool = False, retries: int = 3, progress: bool = True) -> Report:
    """`glam slice args` over Ray: each chunk of `chunk_size` recordings sliced into a part
    (`--shard`), the parts packed by `glam slice --merge` into args' `--out`: the shards and
    manifest one machine writes. The parts are deleted once packed. `--resume` in `args` means
    `resume=True`."""
    import glam

    rest, own = _split_args(args)
    out = Path(_needed(own.get("--out"), "--out", "the samples' folder"))
    recordings = Path(_needed(_options(rest, "--recordings").recordings, "--recordings", "a folder of recordings"))
    if not recordings.is_dir():
        raise ValueError(f"--recordings {recordings}: not a folder")
    total = sum(1 for p in recordings.iterdir() if p.suffix == ".mcap")
    job = _Job("slice", rest, total, "recordings", _positive(chunk_size), out, out.with_name(out.name + ".chunks"))
    report, folders = _run(job, address=address, cpus_per_task=cpus_per_task, resume=resume or bool(own.get("--resume")),
                           retries=retries, progress=progress)
    glam.cli(["slice", *rest, "--merge", *map(str, folders), "--out", str(out)])
    shutil.rmtree(job.kept)
    return report


def score(args: list[str], *, address: str | None = None, chunk_size: int = 4, cpus_per_task: int = 2,
          resume: bool = False, retries: int = 3, progress: bool = True) -> Report:
    """`glam score args` over Ray: the per-sample rows of args' `--out` (`.csv` or JSON lines)
    as one machine writes them, in shard order; `chunk_size` shards per task."""
    rest, own = _split_args(args)
    out = Path(_needed(own.get("--out"), "--out", "the scores' file"))
    samples = _needed(_options(rest, "--samples").samples, "--samples", "a folder of shards")
    total = len(list(Path(samples).rglob("*.safetensors")))
    name = "scores" + out.suffix
    job = _Job("score", rest, total, "shards", _positive(chunk_size), out, out.with_name(out.name + ".chunks"), name)
    report, folders = _run(job, address=address, cpus_per_task=cpus_per_task, resume=resume, retries=retries,
                           progress=progress)
    csv = out.suffix == ".csv"
    with open(out, "w") as joined:
        for i, f in enumerate(folders):
            lines = (f / name).read_text().splitlines(keepends=True)
            joined.writelines(lines if i == 0 or not csv else lines[1:])
    return report


def _positive(chunk_size: int) -> int:
    if chunk_size < 1:
        raise ValueError("chunk_size: expected >= 1")
    return chunk_size


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m glam.cluster",
        description="glam commands over a Ray cluster; the arguments after -- are the command's own.",
    )
    sub = p.add_subparsers(dest="command", required=True)
    for name, unit in (("eval", "episodes"), ("record", "episodes"), ("slice", "recordings"), ("score", "shards")):
        c = sub.add_parser(name, help=f"glam {name}, its {unit} in chunks over the cluster")
        c.add_argument("--address", default=None, help="a running cluster's address ('auto'); none: a local Ray")
        c.add_argument("--chunk-size", type=int, default=4, help=f"{unit} per task")
        c.add_argument("--cpus-per-task", type=int, default=2, help="each task's num_cpus and engine threads")
        c.add_argument("--retries", type=int, default=3, help="times a chunk whose worker died is run again")
        c.add_argument("--resume", action="store_true", help="run only the chunks not yet kept")
        c.add_argument("glam_args", nargs=argparse.REMAINDER, help=f"glam {name}'s options (after --)")
    a = p.parse_args(argv)
    args = a.glam_args[1:] if a.glam_args[:1] == ["--"] else a.glam_args
    run = {"eval": eval, "record": record, "slice": slice, "score": score}[a.command]
    try:
        report = run(args, address=a.address, chunk_size=a.chunk_size, cpus_per_task=a.cpus_per_task,
                     resume=a.resume, retries=a.retries)
    except (ValueError, ClusterError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(f"{report.ran} of {report.chunks} chunks run in {report.seconds:.1f} s; results in {report.out}")
    print(report.table())
    return 0


if __name__ == "__main__":
    sys.exit(main())
