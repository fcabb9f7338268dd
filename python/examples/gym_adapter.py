#!/usr/bin/env python3
"""GLaM Nav driven by a simulator that is not the engine's: a gym-style environment written
here in numpy (one room, one chair, four ray-marched depth cameras, a made-up feature encoder),
adapted to the observation dict of `glam.NavAgent.act`.

    python python/examples/gym_adapter.py [--steps 200] [--agent glam|frontier]

The adapter is `observation()`: it names each camera's intrinsics and pose on the robot
(OpenCV camera axes), the depth, the features and the detections, in the units that
`glam.NavAgent` documents.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import glam

MODEL = Path(__file__).resolve().parents[2] / "models" / "glam-tiny"
FLOOR, WALL, CHAIR = 0, 1, 2
D_F = 32


class RoomEnv:
    """A 6 x 4 m room with a chair; gym's reset() / step(action) -> (obs, reward, done, info)."""

    cell = 0.05
    size = (6.0, 4.0)
    chair = ((4.6, 2.6), (5.1, 3.1), 0.8)  # min corner, max corner, height
    width = height = 32
    eye = 0.88

    def __init__(self, seed: int = 0):
        rng = np.random.default_rng(seed)
        # The encoder: one unit direction per surface class, as a frozen VLM would give.
        dirs = rng.normal(size=(3, D_F)).astype(np.float32)
        self.classes = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
        self.noise = np.random.default_rng(seed + 1)
        self.focal = self.width / 2 / math.tan(math.radians(45))

    def reset(self):
        self.pose = np.array([1.0, 1.0, 0.3])
        self.steps = 0
        return self._render(collided=False)

    def step(self, action: str):
        x, y, yaw = self.pose
        collided = False
        if action == "move_forward":
            nx, ny = x + 0.25 * math.cos(yaw), y + 0.25 * math.sin(yaw)
            if self._solid(np.array([nx]), np.array([ny]), np.array([0.3]))[0] != FLOOR or not self._inside(nx, ny, 0.2):
                collided = True
            else:
                self.pose[:2] = nx, ny
        elif action in ("turn_left", "turn_right"):
            self.pose[2] += math.radians(30) * (1 if action == "turn_left" else -1)
        self.steps += 1
        done = action == "stop" or self.steps >= 500
        return self._render(collided), 0.0, done, {"distance": self.distance()}

    def distance(self) -> float:
        (lx, ly), (hx, hy), _ = self.chair
        x, y = self.pose[:2]
        return math.hypot(max(lx - x, 0, x - hx), max(ly - y, 0, y - hy))

    def _inside(self, x, y, margin=0.0):
        return margin <= x <= self.size[0] - margin and margin <= y <= self.size[1] - margin

    def _solid(self, x, y, z):
        """The class of what occupies world points (FLOOR where nothing does)."""
        (lx, ly), (hx, hy), ch = self.chair
        out = np.full(x.shape, FLOOR)
        wall = (x <= 0) | (y <= 0) | (x >= self.size[0]) | (y >= self.size[1])
        out[wall] = WALL
        out[(x >= lx) & (x <= hx) & (y >= ly) & (y <= hy) & (z <= ch)] = CHAIR
        return out

    def camera_to_robot(self, view: int) -> np.ndarray:
        """View 0 looks along robot x, then left, back, right; 0.88 m above the floor."""
        a = view * math.pi / 2
        rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
        opencv = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]])  # camera x right, y down, z forward
        m = np.eye(4, dtype=np.float32)
        m[:3, :3] = rz @ opencv
        m[:3, 3] = [0, 0, self.eye]
        return m

    def _render(self, collided: bool) -> dict:
        w, h, f = self.width, self.height, self.focal
        u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
        rays_cam = np.stack([(u - w / 2) / f, (v - h / 2) / f, np.ones_like(u)], -1).reshape(-1, 3)
        x, y, yaw = self.pose
        robot = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
        depth = np.zeros((4, h, w), np.float32)
        feats = np.zeros((4, h, w, D_F), np.float32)
        detections = []
        for view in range(4):
            c2r = self.camera_to_robot(view)
            dirs = rays_cam @ (robot @ c2r[:3, :3]).T
            origin = np.array([x, y, self.eye])
            hit_z = np.zeros(len(dirs))
            hit_class = np.full(len(dirs), -1)
            for t in np.arange(0.05, 8.0, 0.03):  # march along z (the camera's depth) in 3 cm steps
                p = origin + dirs * t
                cls = self._solid(p[:, 0], p[:, 1], p[:, 2])
                floor = p[:, 2] <= 0
                new = (hit_class < 0) & ((cls != FLOOR) | floor)
                hit_class[new] = np.where(floor[new], FLOOR, cls[new])
                hit_z[new] = t
            depth[view] = hit_z.reshape(h, w)
            cls = np.clip(hit_class, 0, 2).reshape(h, w)
            f_view = self.classes[cls] + 0.05 * self.noise.normal(size=(h, w, D_F)).astype(np.float32)
            feats[view] = f_view / np.linalg.norm(f_view, axis=-1, keepdims=True)
            mask = (hit_class.reshape(h, w) == CHAIR) & (depth[view] > 0)
            if mask.sum() >= 4:
                detections.append({"view": view, "category": "chair", "confidence": 0.9, "mask": mask})
        return {"depth": depth, "features": feats, "detections": detections, "collided": collided}

    def observation(self, raw: dict) -> dict:
        """The adapter: this environment's output as `glam.NavAgent.act` takes it."""
        f, w, h = self.focal, self.width, self.height
        return {
            "pose": self.pose.astype(np.float32),
            "depth": raw["depth"],
            "intrinsics": np.tile(np.array([f, f, w / 2, h / 2], np.float32), (4, 1)),
            "camera_to_robot": np.stack([self.camera_to_robot(i) for i in range(4)]).astype(np.float32),
            "features": raw["features"],
            "feature_stride": 1,
            "detections": raw["detections"],
            "collided": raw["collided"],
            "goal": "chair",
            "goal_feature": self.classes[CHAIR].astype(np.float32),
        }


def main(max_steps: int = 200, agent_kind: str = "glam") -> dict:
    env = RoomEnv()
    agent = glam.NavAgent(str(MODEL), {"agent": agent_kind, "backend": "cpu"})
    agent.reset()
    raw = env.reset()
    actions = []
    done = False
    while not done and len(actions) < max_steps:
        action = agent.act(env.observation(raw))
        actions.append(action)
        raw, _, done, info = env.step(action)
        if len(actions) % 20 == 0:
            print(f"step {len(actions)}: {action}, {info['distance']:.2f} m from the chair", flush=True)
    result = {"steps": len(actions), "actions": actions, "stopped": actions[-1] == "stop",
              "distance_m": env.distance(), "success": actions[-1] == "stop" and env.distance() <= 1.0}
    print(f"{result['steps']} steps, stopped {result['stopped']}, {result['distance_m']:.2f} m from the chair, "
          f"success {result['success']}")
    return result


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--agent", default="glam")
    args = ap.parse_args()
    main(args.steps, args.agent)
