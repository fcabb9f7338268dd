"""The Python package against the engine's own commands: `glam predict` and `glam eval` (run as
the release binary), files read back here with a safetensors reader of a few lines."""
from __future__ import annotations

import json
import math
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import glam

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "glam-tiny"
BIN = Path(os.environ.get("GLAM_BIN", ROOT / "target" / "release" / "glam"))
DTYPES = {"F32": np.float32, "I32": np.int32, "I64": np.int64, "U8": np.uint8, "BOOL": np.bool_}


def read_safetensors(path: Path) -> dict[str, np.ndarray]:
    raw = path.read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8:8 + n])
    body = raw[8 + n:]
    out = {}
    for name, t in header.items():
        if name == "__metadata__":
            continue
        lo, hi = t["data_offsets"]
        out[name] = np.frombuffer(body[lo:hi], dtype=DTYPES[t["dtype"]]).reshape(t["shape"])
    return out


def run(*args: str) -> str:
    if not BIN.exists():
        pytest.fail(f"{BIN} is missing: build it with `cargo build --release` (or set GLAM_BIN)")
    done = subprocess.run([str(BIN), *args], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.fixture(scope="module")
def predictor() -> glam.Predictor:
    return glam.Predictor(str(MODEL), backend="cpu")


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def test_predictions_equal_glam_predict_bit_for_bit(predictor, tmp_path):
    inputs = read_safetensors(MODEL / "example.in.safetensors")
    out_file = tmp_path / "out.safetensors"
    run("predict", "--model", str(MODEL), "--backend", "cpu", "--output", str(out_file))
    want = read_safetensors(out_file)
    got = predictor.predict({k: np.ascontiguousarray(v) for k, v in inputs.items()})
    assert set(got) == set(want)
    for name in want:
        assert same_bits(got[name], want[name]), name
    scored = predictor.score(dict(inputs))
    for name in ("loss", "loss_map", "loss_waypoint", "has_map_target"):
        assert same_bits(scored[name], want[name]), name


def test_goal_text_replaces_the_goal_ids(predictor, tmp_path):
    inputs = read_safetensors(MODEL / "example.in.safetensors")
    out_file = tmp_path / "goal.safetensors"
    run("predict", "--model", str(MODEL), "--backend", "cpu", "--goal", "find a chair", "--output", str(out_file))
    want = read_safetensors(out_file)
    got = predictor.predict(dict(inputs), goal="find a chair")
    for name in ("future_map", "waypoints"):
        assert same_bits(got[name], want[name]), name
    plain = predictor.predict(dict(inputs))
    assert not same_bits(got["waypoints"], plain["waypoints"])  # the goal changed the prediction


def test_a_cached_context_reads_as_a_full_prediction(predictor):
    inputs = read_safetensors(MODEL / "example.in.safetensors")
    full = predictor.predict(dict(inputs))
    names = ("map_features", "map_coords", "map_mask", "goal_ids", "goal_mask", "pose")
    for b in range(inputs["pose"].shape[0]):
        ctx = predictor.context({k: inputs[k][b] for k in names})
        assert len(ctx) > 1
        q = inputs["query_coords"][b]
        got = ctx.read(q)
        for name in ("future_map", "waypoint_latents", "waypoints"):
            assert same_bits(got[name], full[name][b]), (b, name)
        # A second read with other queries: the waypoints do not depend on which coords are asked
        # (up to the rounding of products over a different number of rows).
        again = ctx.read(q[:, :3] + 1)
        np.testing.assert_allclose(again["waypoints"], full["waypoints"][b], rtol=1e-5, atol=1e-5)
        assert again["future_map"].shape == (q.shape[0], 3, predictor.config["d_f"])


def test_bad_arrays_raise_clear_exceptions(predictor):
    inputs = dict(read_safetensors(MODEL / "example.in.safetensors"))
    wrong_dtype = dict(inputs, map_features=inputs["map_features"].astype(np.float64))
    with pytest.raises(TypeError, match="map_features"):
        predictor.predict(wrong_dtype)
    wrong_shape = dict(inputs, map_features=inputs["map_features"][:, :-1])
    with pytest.raises(ValueError, match="map_features"):
        predictor.predict(wrong_shape)
    missing = {k: v for k, v in inputs.items() if k != "pose"}
    with pytest.raises(ValueError, match="pose"):
        predictor.predict(missing)
    no_targets = {k: v for k, v in inputs.items() if not k.startswith(("target", "waypoint_mask"))}
    with pytest.raises(ValueError, match="no targets"):
        predictor.score(no_targets)
    with pytest.raises(ValueError, match="backend"):
        glam.Predictor(str(MODEL), backend="tpu")
    with pytest.raises(ValueError, match="config.json|glam.json|No such file"):
        glam.Predictor(str(ROOT / "no-such-model"))


@pytest.fixture(scope="module")
def one_episode(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("episodes") / "val1.json"
    run("sim", "episodes", "--split", "val", "--count", "1", "--seed", "11", "--out", str(path))
    return path


def test_an_episode_through_nav_agent_act_matches_glam_eval(one_episode, tmp_path):
    out = tmp_path / "eval"
    run("eval", "--agent", "glam", "--model", str(MODEL), "--episodes", str(one_episode), "--workers", "1",
        "--backend", "cpu", "--pictures", "0", "--out", str(out))
    want = json.loads((out / "glam" / "episodes.jsonl").read_text().splitlines()[0])
    sim = glam.Sim(episodes=str(one_episode), d_f=predictor_d_f())
    agent = glam.NavAgent(str(MODEL), {"agent": "glam", "backend": "cpu"})
    agent.reset()
    obs = sim.reset(0)
    while not obs["done"]:
        obs = sim.step(agent.act(obs))
    got = sim.metrics()
    assert got["steps"] > 1
    for key in ("success", "spl", "steps", "path_length", "distance_to_goal", "collisions", "false_stop",
                "timeout", "path_to_first_target"):
        assert key in want, key
        # The same f32 values (the file prints them in f32's shortest form).
        assert (got[key] is None and want[key] is None) or np.float32(got[key]) == np.float32(want[key]), \
            (key, got[key], want[key])


def test_sim_takes_hard_homes_from_its_argument_and_from_an_episode_file(tmp_path):
    sim = glam.Sim(split="val", count=1, seed=4, homes="hard")
    assert sim.episode(0)["homes"] == "hard"
    path = tmp_path / "hard1.json"
    run("sim", "episodes", "--split", "val", "--homes", "hard", "--count", "1", "--seed", "4", "--out", str(path))
    from_file = glam.Sim(episodes=str(path))
    assert from_file.episode(0) == sim.episode(0)
    # The same episode runs the same in both: the file carries its homes.
    a, b = sim.reset(0), from_file.reset(0)
    assert np.array_equal(a["depth"], b["depth"])
    assert "homes" not in glam.Sim(split="val", count=1, seed=4).episode(0)
    with pytest.raises(ValueError, match="homes"):
        glam.Sim(split="val", count=1, homes="medium")


def predictor_d_f() -> int:
    return json.loads((MODEL / "glam.json").read_text())["d_f"]


def test_observation_frames_are_as_documented(one_episode):
    obs = glam.Sim(episodes=str(one_episode)).reset(0)
    front = obs["camera_to_robot"][0]
    assert np.allclose(front, [[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0.88], [0, 0, 0, 1]], atol=1e-6)
    # The docstring's worked example: robot at (2, 1, pi/2), centre pixel at 3 m.
    yaw = math.pi / 2
    robot_to_world = np.array([[math.cos(yaw), -math.sin(yaw), 0, 2], [math.sin(yaw), math.cos(yaw), 0, 1],
                               [0, 0, 1, 0], [0, 0, 0, 1]])
    world = robot_to_world @ front @ np.array([0, 0, 3, 1])
    assert np.allclose(world[:3], [2, 4, 0.88], atol=1e-5)
    v, h, w = obs["depth"].shape
    assert obs["features"].shape == (v, h, w, 32) and obs["feature_stride"] == 1


def test_memory_round_trip_and_questions(one_episode, tmp_path):
    sim = glam.Sim(episodes=str(one_episode))
    mem = glam.Memory(voxel_size=0.1, d_f=32)
    obs = sim.reset(0)
    for step, action in enumerate(["turn_left"] * 6 + ["move_forward"] * 4):
        mem.observe(obs, step)
        obs = sim.step(action)
    assert len(mem) > 100
    path = tmp_path / "memory.bin"
    mem.save(str(path))
    back = glam.Memory.load(str(path))
    assert back == mem and len(back) == len(mem)
    assert [l["id"] for l in back.landmarks] == [l["id"] for l in mem.landmarks]
    tokens = mem.map_tokens(obs["pose"], h=4, n=64)
    assert tokens["map_features"].shape == (256, 32) and tokens["map_mask"][192:].sum() > 0
    assert tokens["map_mask"][:192].sum() == 0  # one step of history: the older three are padding
    for cat in {l["category"] for l in mem.landmarks}:
        assert cat in mem.ask(f"where is the {cat}?", (0.0, 0.0, 0.0))["text"]
    mem.render(str(tmp_path / "memory.png"))
    assert (tmp_path / "memory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    path.write_bytes(path.read_bytes()[:-10])
    with pytest.raises(ValueError, match="memory.bin"):
        glam.Memory.load(str(path))


def test_bad_observations_raise_clear_exceptions(one_episode):
    obs = glam.Sim(episodes=str(one_episode)).reset(0)
    agent = glam.NavAgent(None, {"agent": "frontier"})
    with pytest.raises(KeyError, match="depth"):
        agent.act({k: v for k, v in obs.items() if k != "depth"})
    with pytest.raises(ValueError, match="features"):
        agent.act(dict(obs, features=obs["features"][:, :-1]))
    with pytest.raises(TypeError, match="depth"):
        agent.act(dict(obs, depth=obs["depth"].astype(np.float64)))
    with pytest.raises(ValueError, match="rigid"):
        agent.act(dict(obs, camera_to_robot=obs["camera_to_robot"] * 2))
    with pytest.raises(ValueError, match="config"):
        glam.NavAgent(None, {"agnet": "frontier"})
    with pytest.raises(ValueError, match="unknown agent"):
        glam.NavAgent(None, {"agent": "teleport"})


def test_the_external_simulator_example_runs():
    sys.path.insert(0, str(ROOT / "python" / "examples"))
    import gym_adapter

    result = gym_adapter.main(max_steps=40)
    assert result["steps"] >= 1 and set(result["actions"]) <= {"move_forward", "turn_left", "turn_right", "stop"}
