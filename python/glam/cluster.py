"""`glam eval` over a Ray cluster: the episodes cut into chunks, each chunk a Ray task that runs
the engine on its node through the bindings (`glam.cli`), and the results merged into exactly the
files one machine's `glam eval` writes (`glam eval --merge`), so `glam compare` and every reader
work unchanged.

    python -m glam.cluster eval --address auto --chunk-size 8 --cpus-per-task 4 -- \\
        --agent glam,retrieval --episodes episodes.json --out runs/eval

    import glam.cluster
    report = glam.cluster.eval(["--agent", "frontier", "--count", "8", "--out", "runs/x"])

`address=None` starts a local Ray; `"auto"` joins a running cluster. The model folder and the
episode file are read on each worker's node, at their absolute paths (the driver resolves
relative ones): a shared file system, the same paths on every node, or a one-node cluster. `--out` is written by the driver only: the chunks' results come back through
Ray's object store and are kept under OUT/chunks/ until the merge, so a run stopped and started
again with `resume=True` runs only the chunks not yet written.

A chunk is the unit of retry: a worker that dies mid-chunk (its process killed, its node lost)
is retried by Ray up to `retries` times, and a chunk's episodes are deterministic, so the merged
result is the uninterrupted run's. A chunk that fails for good (its command's error) is reported
by its episodes and the message, the other chunks complete and are kept, and no merged result is
written.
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

# The `glam eval` options the driver decides for every chunk; the rest pass through as given.
_DRIVER_OPTIONS = {"--out": 1, "--workers": 1, "--resume": 0, "--shard": 1, "--merge": 1}


class ClusterError(RuntimeError):
    """Chunks that failed for good: `failed` maps each chunk's episode range to its error."""

    def __init__(self, failed: dict[str, str], out: Path):
        self.failed = failed
        lines = "\n".join(f"  {k}: {v}" for k, v in failed.items())
        super().__init__(
            f"{len(failed)} chunk(s) failed; the others are kept in {out / 'chunks'} "
            f"(resume=True runs only the failed ones):\n{lines}"
        )


@dataclass
class Node:
    host: str
    episodes: int = 0
    steps: int = 0
    seconds: float = 0.0

    @property
    def steps_per_second(self) -> float:
        return self.steps / self.seconds if self.seconds > 0 else 0.0


@dataclass
class Report:
    """What a cluster run did: where its results are, its chunks, and each node's share."""

    out: Path
    chunks: int
    ran: int
    seconds: float
    nodes: dict[str, Node] = field(default_factory=dict)

    def table(self) -> str:
        rows = ["| node | episodes | steps | steps/s (per task) |", "|---|---|---|---|"]
        for n in sorted(self.nodes.values(), key=lambda n: n.host):
            rows.append(f"| {n.host} | {n.episodes} | {n.steps} | {n.steps_per_second:.1f} |")
        return "\n".join(rows)


def _split_args(args: list[str]) -> tuple[list[str], dict[str, str | bool]]:
    """The pass-through arguments and the driver's own options (see _DRIVER_OPTIONS)."""
    rest: list[str] = []
    own: dict[str, str | bool] = {}
    i = 0
    while i < len(args):
        a = args[i]
        key, eq, value = a.partition("=")
        if key in _DRIVER_OPTIONS:
            if _DRIVER_OPTIONS[key] == 0:
                own[key] = True
            elif eq:
                own[key] = value
            else:
                if i + 1 >= len(args):
                    raise ValueError(f"{key}: expected a value")
                own[key] = args[i + 1]
                i += 1
        else:
            rest.append(a)
        i += 1
    if "--shard" in own or "--merge" in own:
        raise ValueError("--shard and --merge are the cluster's to set: leave them out")
    # The model and the episodes as absolute paths: a worker does not run in the driver's folder.
    for i, a in enumerate(rest[:-1]):
        if a in ("--model", "--episodes") and Path(rest[i + 1]).exists():
            rest[i + 1] = str(Path(rest[i + 1]).resolve())
    return rest, own


def _episode_count(args: list[str]) -> int:
    """How many episodes `glam eval args` runs (its --episodes file, or --count of --split)."""
    import glam

    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--episodes")
    p.add_argument("--split", default="val")
    p.add_argument("--homes", default="easy")
    p.add_argument("--count", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    known, _ = p.parse_known_args(args)
    sim = glam.Sim(episodes=known.episodes, split=known.split, count=known.count, seed=known.seed, homes=known.homes)
    return len(sim)


def _agents(args: list[str]) -> list[str]:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--agent", default="glam")
    known, _ = p.parse_known_args(args)
    return [a for a in known.agent.split(",") if a]


def _bounds(k: int, n: int, total: int) -> tuple[int, int]:
    """Chunk k of n: episodes [a, b), as `glam eval --shard k/n` cuts them."""
    return k * total // n, (k + 1) * total // n


def _run_chunk(args: list[str], agents: list[str], k: int, n: int, threads: int) -> dict:
    """One chunk on this node: `glam eval --shard k/n` into a scratch folder, read back."""
    import glam

    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"glam-chunk-{k}-") as tmp:
        glam.cli(
            ["--threads", str(threads), "eval", *args, "--shard", f"{k}/{n}", "--out", tmp,
             "--workers", str(threads)]
        )
        out: dict = {"host": socket.gethostname(), "agents": {}}
        for a in agents:
            d = Path(tmp) / a
            out["agents"][a] = {
                "progress": (d / "progress.jsonl").read_text(),
                "settings": (d / "settings.json").read_text(),
                "pictures": {p.name: p.read_bytes() for p in d.glob("*.png")},
            }
    out["seconds"] = time.perf_counter() - start
    return out


def _write_chunk(folder: Path, result: dict) -> None:
    """A finished chunk's results under OUT/chunks/K, whole or not at all (a rename)."""
    tmp = folder.with_name(folder.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    for a, r in result["agents"].items():
        d = tmp / a
        d.mkdir(parents=True)
        (d / "progress.jsonl").write_text(r["progress"])
        (d / "settings.json").write_text(r["settings"])
        for name, data in r["pictures"].items():
            (d / name).write_bytes(data)
    (tmp / "chunk.json").write_text(json.dumps({"host": result["host"], "seconds": result["seconds"]}) + "\n")
    shutil.rmtree(folder, ignore_errors=True)
    tmp.rename(folder)


def _steps(folder: Path, agents: list[str]) -> tuple[int, int]:
    """Episodes and simulator steps a written chunk holds (over its agents)."""
    episodes = steps = 0
    for a in agents:
        for line in (folder / a / "progress.jsonl").read_text().splitlines():
            episodes += 1
            steps += json.loads(line)["steps"]
    return episodes, steps


class _Bar:
    """One line on stderr across the cluster: episodes done, their rate, the time left."""

    def __init__(self, total: int, done: int, show: bool):
        self.total, self.done, self.show = total, done, show
        self.start, self.base = time.perf_counter(), done

    def add(self, n: int) -> None:
        self.done += n
        if not self.show:
            return
        elapsed = time.perf_counter() - self.start
        rate = (self.done - self.base) / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        width = 30
        filled = width * self.done // max(self.total, 1)
        sys.stderr.write(
            f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} episodes, "
            f"{rate:.2f}/s, {left / 60:.1f} min left  "
        )
        sys.stderr.flush()

    def close(self) -> None:
        if self.show:
            sys.stderr.write("\n")


def eval(
    args: list[str],
    *,
    address: str | None = None,
    chunk_size: int = 4,
    cpus_per_task: int = 2,
    resume: bool = False,
    retries: int = 3,
    progress: bool = True,
) -> Report:
    """`glam eval args` over Ray, its files in args' `--out` as one machine writes them.

    `chunk_size` episodes per task (each agent of the run on them), `cpus_per_task` the task's
    `num_cpus` and its engine's threads (`--workers` in `args` is ignored); `--resume` there
    means `resume=True`."""
    import glam
    import ray

    if chunk_size < 1 or cpus_per_task < 1:
        raise ValueError("chunk_size and cpus_per_task: expected >= 1")
    rest, own = _split_args(args)
    resume = resume or bool(own.get("--resume"))
    out = Path(str(own.get("--out", "runs/eval")))
    agents = _agents(rest)
    total = _episode_count(rest)
    if total == 0:
        raise ValueError("no episodes to run")
    n = (total + chunk_size - 1) // chunk_size
    chunks = out / "chunks"
    plan = {"args": rest, "episodes": total, "chunks": n, "agents": agents}
    plan_path = chunks / "plan.json"
    if resume and plan_path.exists():
        before = json.loads(plan_path.read_text())
        if before != plan:
            raise ValueError(f"{plan_path}: resume=True with another run's plan (theirs {before}, ours {plan})")
    else:
        shutil.rmtree(chunks, ignore_errors=True)
    chunks.mkdir(parents=True, exist_ok=True)
    plan_path.write_text(json.dumps(plan, indent=2) + "\n")
    folder = [chunks / f"{k:05d}" for k in range(n)]
    todo = [k for k in range(n) if not folder[k].is_dir()]

    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=False)
    task = ray.remote(num_cpus=cpus_per_task, max_retries=retries)(_run_chunk)
    start = time.perf_counter()
    bar = _Bar(total * len(agents), sum(_steps(folder[k], agents)[0] for k in range(n) if k not in todo), progress)
    pending = {task.remote(rest, agents, k, n, cpus_per_task): k for k in todo}
    failed: dict[str, str] = {}
    nodes: dict[str, Node] = {}
    while pending:
        [ref], _ = ray.wait(list(pending), num_returns=1)
        k = pending.pop(ref)
        a, b = _bounds(k, n, total)
        try:
            result = ray.get(ref)
        except Exception as e:  # the command's own error, or a worker lost past its retries
            cause = getattr(e, "cause", None) or e
            failed[f"chunk {k} (episodes {a}..{b - 1})"] = " ".join(str(cause).split())
            continue
        _write_chunk(folder[k], result)
        eps, steps = _steps(folder[k], agents)
        node = nodes.setdefault(result["host"], Node(result["host"]))
        node.episodes += eps
        node.steps += steps
        node.seconds += result["seconds"]
        bar.add(eps)
    bar.close()
    if failed:
        raise ClusterError(failed, out)
    glam.cli(["eval", *rest, "--merge", *map(str, folder), "--out", str(out)])
    return Report(out=out, chunks=n, ran=len(todo), seconds=time.perf_counter() - start, nodes=nodes)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m glam.cluster",
        description="glam commands over a Ray cluster; the arguments after the command are glam's own.",
    )
    sub = p.add_subparsers(dest="command", required=True)
    e = sub.add_parser("eval", help="glam eval, its episodes in chunks over the cluster")
    e.add_argument("--address", default=None, help="a running cluster's address ('auto'); none: a local Ray")
    e.add_argument("--chunk-size", type=int, default=4, help="episodes per task")
    e.add_argument("--cpus-per-task", type=int, default=2, help="each task's num_cpus and engine threads")
    e.add_argument("--retries", type=int, default=3, help="times a chunk whose worker died is run again")
    e.add_argument("glam_args", nargs=argparse.REMAINDER, help="glam eval's options (after --)")
    a = p.parse_args(argv)
    args = a.glam_args[1:] if a.glam_args[:1] == ["--"] else a.glam_args
    try:
        report = eval(args, address=a.address, chunk_size=a.chunk_size, cpus_per_task=a.cpus_per_task,
                      retries=a.retries)
    except (ValueError, ClusterError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(f"{report.ran} of {report.chunks} chunks run in {report.seconds:.1f} s; results in {report.out}")
    print(report.table())
    return 0


if __name__ == "__main__":
    sys.exit(main())
