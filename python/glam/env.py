"""`glam.SimEnv`: the built-in simulator as a `gymnasium.Env` (see the package's docstring).
Imported on first use of `glam.SimEnv`, since it needs gymnasium and `import glam` does not."""
from __future__ import annotations

from typing import Any

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as e:  # pragma: no cover - depends on the environment
    raise ImportError("glam.SimEnv needs gymnasium (pip install gymnasium)") from e

from . import ACTIONS
from ._glam import Sim

#: The observation dict's arrays: the observation space. Its other keys go into `info`.
ARRAYS = ("pose", "depth", "rgb", "instances", "intrinsics", "camera_to_robot", "features", "goal_feature")


#: The largest finite float32: a bound that says "any finite value" (infinite bounds would
#: admit inf, and gymnasium's checker warns about them).
FINITE = float(np.finfo(np.float32).max)


def _floats(shape: tuple[int, ...], low=-FINITE, high=FINITE) -> spaces.Box:
    return spaces.Box(np.float32(low), np.float32(high), shape, np.float32)


def observation_space(sim: Sim) -> spaces.Dict:
    """The Box of each array of `sim`'s observations, at its rig's shapes (features of stride 1,
    as the simulator's feature service gives them)."""
    rig = sim.rig()
    v, h, w, d_f = rig["views"], rig["height"], rig["width"], sim.d_f
    # x and y are anywhere in the map frame; the simulator keeps yaw in (-pi, pi].
    pose = spaces.Box(np.array([-FINITE, -FINITE, -np.pi], np.float32),
                      np.array([FINITE, FINITE, np.pi], np.float32), dtype=np.float32)
    return spaces.Dict({
        "pose": pose,
        # 0 where nothing was measured, beyond max_depth included.
        "depth": _floats((v, h, w), 0.0, rig["max_depth"]),
        "rgb": spaces.Box(0, 255, (v, h, w, 3), np.uint8),
        "instances": spaces.Box(0, np.iinfo(np.uint32).max, (v, h, w), np.uint32),
        "intrinsics": _floats((v, 4)),
        "camera_to_robot": _floats((v, 4, 4)),
        "features": _floats((v, h, w, d_f)),
        "goal_feature": _floats((d_f,)),
    })


class SimEnv(gym.Env):
    """`glam.Sim` with gymnasium's API: `sim` (or a `glam.Sim(**sim_args)`) runs the episodes."""

    metadata = {"render_modes": []}

    def __init__(self, sim: Sim | None = None, **sim_args: Any):
        self.sim = sim if sim is not None else Sim(**sim_args)
        if len(self.sim) == 0:
            raise ValueError("SimEnv: the simulator has no episodes")
        self.observation_space = observation_space(self.sim)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self.episode: int | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        if "episode" in options:
            self.episode = int(options["episode"])
        else:
            self.episode = int(self.np_random.integers(len(self.sim)))
        obs, info = self._split(self.sim.reset(self.episode))
        return obs, info

    def step(self, action):
        name = action if isinstance(action, str) else ACTIONS[int(action)]
        obs, info = self._split(self.sim.step(name))
        metrics = self.sim.metrics()
        info["metrics"] = metrics
        # The simulator ends an episode at STOP or when its budget is spent: only the first is
        # the agent's doing (terminated); the second is a time limit (truncated).
        truncated = bool(metrics["timeout"])
        terminated = bool(info["done"]) and not truncated
        reward = 1.0 if terminated and metrics["success"] else 0.0
        return obs, reward, terminated, truncated, info

    def _split(self, full: dict) -> tuple[dict, dict]:
        obs = {k: full[k] for k in ARRAYS}
        info = {k: v for k, v in full.items() if k not in ARRAYS}
        info["episode"] = self.episode
        return obs, info
