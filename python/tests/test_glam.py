"""The Python package against the engine's own commands: `glam predict` and `glam eval` (run as
the release binary), files read back here with a safetensors reader of a few lines."""
from __future__ import annotations

import json
import math
import os
import struct
import subprocess
import sys
import time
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


def test_bf16_products_equal_glam_predict_at_bf16_bit_for_bit(predictor, tmp_path):
    inputs = read_safetensors(MODEL / "example.in.safetensors")
    out_file = tmp_path / "bf16.safetensors"
    run("predict", "--model", str(MODEL), "--backend", "cpu", "--precision", "bf16", "--output", str(out_file))
    want = read_safetensors(out_file)
    bf16 = glam.Predictor(str(MODEL), backend="auto", precision="bf16")
    assert (bf16.backend, bf16.precision, predictor.precision) == ("cpu", "bf16", "f32")
    got = bf16.predict(dict(inputs))
    for name in ("future_map", "waypoint_latents", "waypoints"):
        assert same_bits(got[name], want[name]), name
    assert not same_bits(got["future_map"], predictor.predict(dict(inputs))["future_map"])
    with pytest.raises(ValueError, match="precision"):
        glam.Predictor(str(MODEL), backend="cpu", precision="fp8")
    with pytest.raises(ValueError, match="bf16.*CPU path"):
        glam.Predictor(str(MODEL), backend="gpu", precision="bf16")
    with pytest.raises(ValueError, match="precision"):
        glam.NavAgent(None, {"agent": "frontier", "precision": "f64"})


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


# --- NavAgent settings, state and timings; goal matching; Sim's categories; gymnasium ----------

SIX = glam.Sim(split="val", count=6, seed=11)  # episode 5 is a chair 10 steps away for frontier


def drive(sim: glam.Sim, i: int, agent: glam.NavAgent, edit=lambda obs: obs, limit: int = 10**6):
    """Runs episode `i` of `sim` with `agent` (each observation passed through `edit`) until it is
    over or `limit` actions were taken; returns the actions and the seconds spent in act()."""
    obs, actions, wall = sim.reset(i), [], 0.0
    while not obs["done"] and len(actions) < limit:
        obs = edit(obs)
        t = time.perf_counter()
        actions.append(agent.act(obs))
        wall += time.perf_counter() - t
        obs = sim.step(actions[-1])
    return actions, wall


def documented_config() -> dict:
    """The rows of the docstring's NavAgent config table: key -> default, as written there."""
    doc = glam.__doc__.split("NavAgent config")[1].split("Observations (what")[0]
    rows = [line.split("|")[1:-1] for line in doc.splitlines() if line.startswith("| ")]
    out = {}
    for key, _, default, _ in rows[1:]:  # rows[0] is the header
        key, default = key.strip(), default.strip()
        out[key] = json.loads(default) if default[0] in "0123456789[" else default
    return out


def test_nav_agent_config_defaults_are_the_documented_ones():
    want = documented_config()
    assert len(want) == 34 and "candidate_margin" in want and want["precision"] == "f32"
    got = glam.NavAgent(None, {"agent": "frontier"}).config()
    assert set(got) == set(want)
    assert got["agent"] == "frontier" and want["agent"] == "glam"
    for key in set(want) - {"agent"}:
        assert got[key] == want[key], (key, got[key], want[key])
    assert glam.NavAgent(str(MODEL), {"backend": "cpu"}).config()["agent"] == "glam"


def test_nav_agent_takes_every_agent_setting_and_checks_it():
    changed = {"replan_every": 3, "history_every": 2, "stop_radius": 1.25, "verify_confidence": 0.75,
               "verify_observations": 4, "confirm_range": 1.5, "check_similarity": 0.5, "look_alike_margin": 0.05, "look_alike_votes": 4, "look_alike_per_vote": 0.2, "keep_confidence": 0.5, "cell": 0.2, "body": [0.2, 1.25], "radius": 0.25,
               "min_frontier_cells": 8, "eye_height": 1.0, "blocked_steps": 0, "turn_limit": 6,
               "revisit_distance": 3.5, "candidate_margin": -0.25, "waypoint_weight": 0.5, "path_weight": 0.125, "switch_margin": 0.25, "query_radius": 2.5, "query_decay": 0.05,
               "place_spacing": 2.0, "place_reach": 6.0, "place_weight": 0.05, "place_score": "dot", "max_range": 5.0}
    defaults = glam.NavAgent(None, {"agent": "frontier"}).config()
    assert all(defaults[k] != v for k, v in changed.items())  # each one is a change
    for kind in ("frontier", "vlfm", "retrieval"):
        got = glam.NavAgent(None, dict(changed, agent=kind)).config()
        assert got == dict(defaults, **changed, agent=kind)
    bad = [("stop_radius", "far"), ("stop_radius", -1.0), ("stop_radius", float("nan")), ("radius", -0.1),
           ("verify_confidence", 1.5), ("keep_confidence", -0.1), ("replan_every", 0), ("replan_every", 2.5),
           ("replan_every", True), ("history_every", -1), ("verify_observations", 0), ("turn_limit", 0),
           ("min_frontier_cells", 0), ("blocked_steps", -1), ("body", [1.5, 0.1]), ("body", [0.1]),
           ("body", "tall"), ("eye_height", 0), ("revisit_distance", -2.0), ("waypoint_weight", -1.0),
           ("path_weight", float("nan")), ("candidate_margin", float("inf")), ("max_range", 0.0), ("cell", 0.0), ("confirm_range", 0.0),
           ("check_similarity", 1.5), ("look_alike_margin", -0.1), ("look_alike_votes", 0), ("place_weight", -0.5), ("place_spacing", -1.0), ("place_reach", 0.0),
           ("place_score", "sine"), ("place_score", 1.0),
           ("agent", 3), ("backend", "tpu"), ("turn_limit", 2**40)]
    for key, value in bad:
        with pytest.raises(ValueError, match=f"config: {key}"):
            glam.NavAgent(None, {"agent": "frontier", key: value})
    with pytest.raises(ValueError, match="unknown key .stop_radus..*stop_radius.*revisit_distance"):
        glam.NavAgent(None, {"agent": "frontier", "stop_radus": 2.0})


def test_agent_settings_change_when_it_stops():
    by_default, _ = drive(SIX, 5, glam.NavAgent(None, {"agent": "frontier"}))
    ok = SIX.metrics()
    assert by_default[-1] == "stop" and ok["success"]
    # A huge stop radius with any detection verified, confirmed from as far: STOP at the first
    # sight of a chair, from afar.
    eager, _ = drive(SIX, 5, glam.NavAgent(None, {"agent": "frontier", "stop_radius": 3.0, "confirm_range": 3.0,
                                                  "verify_confidence": 0.0, "verify_observations": 1}))
    early = SIX.metrics()
    assert eager[-1] == "stop" and len(eager) < len(by_default)
    assert early["false_stop"] and early["distance_to_goal"] > ok["distance_to_goal"]
    # Never verified: no STOP at all, within ten times the steps the default took.
    never, _ = drive(SIX, 5, glam.NavAgent(None, {"agent": "frontier", "verify_observations": 10**6}),
                     limit=10 * len(by_default))
    assert len(never) == 10 * len(by_default) and "stop" not in never


@pytest.mark.parametrize("kind", ["frontier", "retrieval"])
def test_the_goal_matches_detections_ignoring_case(kind):
    goal = SIX.episode(5)["goal"]
    assert goal == goal.lower() != goal.upper()
    runs = {}
    for g in (goal, goal.upper(), goal.title(), "sofa"):
        actions, _ = drive(SIX, 5, glam.NavAgent(None, {"agent": kind}), edit=lambda obs: dict(obs, goal=g))
        runs[g] = (actions, SIX.metrics())
    assert runs[goal][0][-1] == "stop" and runs[goal][1]["success"]
    assert runs[goal.upper()] == runs[goal] and runs[goal.title()] == runs[goal]
    # The control: another category (the goal feature kept) is not the goal.
    assert runs["sofa"][0] != runs[goal][0]


def test_the_step_key_is_optional():
    obs = SIX.reset(5)
    with_step, without = glam.NavAgent(None, {"agent": "frontier"}), glam.NavAgent(None, {"agent": "frontier"})
    for _ in range(8):
        a = with_step.act(obs)
        assert without.act({k: v for k, v in obs.items() if k != "step"}) == a
        obs = SIX.step(a)
    assert obs["step"] == 8
    with pytest.raises(ValueError, match="step"):
        without.act(dict(obs, step=-1))


@pytest.mark.parametrize("model", [None, MODEL])
def test_state_and_timings_after_an_episode_that_stops(model):
    kind = "frontier" if model is None else "glam"
    agent = glam.NavAgent(model and str(model), {"agent": kind, "backend": "cpu"})
    assert agent.state() == {"mode": "start", "subgoal": None, "verified": None, "frontiers": []}
    assert agent.timings()["steps"] == 0
    actions, wall = drive(SIX, 5, agent)
    assert actions[-1] == "stop"
    state, config = agent.state(), agent.config()
    assert state["mode"] == "stop"
    landmark = state["verified"]
    assert landmark["category"] == SIX.episode(5)["goal"]
    assert landmark["confidence"] >= config["verify_confidence"]
    assert landmark["observations"] >= config["verify_observations"]
    assert len(landmark["centroid"]) == 3 and isinstance(landmark["id"], int)
    t = agent.timings()
    assert t["steps"] == len(actions)
    parts = ("features_ms", "memory_ms", "predictor_ms", "planner_ms")
    assert all(t[p] >= 0 for p in parts) and t["memory_ms"] > 0
    assert sum(t[p] for p in parts) * t["steps"] <= wall * 1e3
    # Only GLaM runs a predictor.
    assert (t["predictor_ms"] > 0) == (model is not None)
    # A new episode averages over its own steps only.
    agent.reset()
    drive(SIX, 5, agent, limit=3)
    assert agent.timings()["steps"] == 3 and agent.state()["mode"] != "stop"


def test_state_modes_and_subgoals_along_an_episode():
    agent = glam.NavAgent(None, {"agent": "frontier"})
    obs, modes = SIX.reset(0), []
    while not obs["done"]:
        obs = SIX.step(agent.act(obs))
        s = agent.state()
        modes.append(s["mode"])
        if s["mode"] == "explore":
            assert s["subgoal"] is not None and len(s["subgoal"]) == 2
    assert set(modes) <= {"explore", "approach", "revisit", "look", "stop"}
    assert modes[0] == "explore" and modes[-1] == "stop" and "approach" in modes


@pytest.mark.parametrize("homes", ["easy", "hard"])
def test_sim_categories_name_every_instance_seen(homes):
    sim = glam.Sim(split="val", count=1, seed=4, homes=homes)
    with pytest.raises(RuntimeError, match="reset"):
        sim.categories()
    obs = sim.reset(0)
    table, ep = sim.categories(), sim.episode(0)
    seen = set()
    for action in ["turn_left"] * 12:
        seen |= set(np.unique(obs["instances"]).tolist()) - {0}
        obs = sim.step(action)
    assert seen and seen <= set(table)
    assert all(table[i] == ep["goal"] for i in ep["goal_instances"])
    assert table[1] == "floor" and table[3] == "wall"
    # Detections of the simulator are of what their pixels show (easy homes: no confusions).
    if homes == "easy":
        for det in obs["detections"]:
            ids = obs["instances"][det["view"]].ravel()[det["pixels"]]
            assert det["category"] in {table[int(i)] for i in ids}
    else:
        assert any(" floor" in table[i] for i in seen)  # the rooms' own surfaces


def test_import_glam_does_not_need_gymnasium():
    # gymnasium made unimportable (a None in sys.modules): glam imports, SimEnv says what it needs.
    code = """import sys
sys.modules['gymnasium'] = None
import glam
glam.Sim(split='val', count=1).reset(0)
try:
    glam.SimEnv
except ImportError as e:
    print(e)
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "glam.SimEnv needs gymnasium (pip install gymnasium)"


def test_sim_env_is_a_gymnasium_env():
    import warnings

    import gymnasium
    from gymnasium.utils.env_checker import check_env

    env = glam.SimEnv(split="val", count=6, seed=11)
    assert isinstance(env, gymnasium.Env) and env.action_space == gymnasium.spaces.Discrete(4)
    assert env.observation_space["depth"].shape == (4, 128, 128)
    assert env.observation_space["features"].shape == (4, 128, 128, 32)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    assert not caught, [str(w.message) for w in caught]
    # An episode through the env is the same as through the Sim (and glam.ACTIONS is its order).
    obs, info = env.reset(options={"episode": 5})
    agent, actions, rewards = glam.NavAgent(None, {"agent": "frontier"}), [], []
    terminated = truncated = False
    while not (terminated or truncated):
        assert obs in env.observation_space
        actions.append(agent.act({**obs, **info}))
        obs, reward, terminated, truncated, info = env.step(glam.ACTIONS.index(actions[-1]))
        rewards.append(reward)
    direct, _ = drive(SIX, 5, glam.NavAgent(None, {"agent": "frontier"}))
    assert actions == direct and info["metrics"] == SIX.metrics()
    assert terminated and not truncated and rewards == [0.0] * (len(actions) - 1) + [1.0]
    # The step budget spent without STOP is a truncation, not a termination.
    env.reset(seed=3)
    for _ in range(env.sim.max_steps):
        _, reward, terminated, truncated, info = env.step("turn_left")
        assert not terminated and reward == 0.0
    assert truncated and info["metrics"]["timeout"] and info["metrics"]["steps"] == env.sim.max_steps


def test_features_of_any_numpy_layout_are_read_alike(tmp_path):
    """C-contiguous features are copied view by view, other layouts element by element: the same
    memory either way."""
    obs = SIX.reset(5)
    agents = [glam.NavAgent(None, {"agent": "frontier"}) for _ in range(3)]
    layouts = [lambda a: a, np.asfortranarray, lambda a: np.repeat(a, 2, axis=-1)[..., ::2]]
    for _ in range(6):
        kept = obs["features"].copy()
        acts = {agent.act(dict(obs, features=layout(obs["features"]), depth=layout(obs["depth"])))
                for agent, layout in zip(agents, layouts)}
        assert len(acts) == 1 and np.array_equal(obs["features"], kept)
        obs = SIX.step(acts.pop())
    files = []
    for k, agent in enumerate(agents):
        agent.save_memory(str(tmp_path / f"m{k}.bin"))
        files.append((tmp_path / f"m{k}.bin").read_bytes())
    assert files[0] == files[1] == files[2]


def test_the_distribution_is_named_after_the_crate():
    # `glam` on the package index is another project; the import name stays `glam`.
    from importlib import metadata

    assert metadata.version("glam-engine") == glam.__version__
    files = metadata.distribution("glam-engine").files or []
    assert any(str(f).startswith("glam/") for f in files), files
