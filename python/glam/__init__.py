"""The GLaM engine from Python.

    import glam
    p = glam.Predictor("models/glam-tiny", backend="auto")     # "cpu", "gpu" or "auto"
    out = p.predict(inputs)          # dict of numpy arrays, the names of `glam predict`
    ctx = p.context(sample)          # one sample's context, run once ...
    more = ctx.read(query_coords)    # ... read with any number of query sets [F, Q, 3]

    agent = glam.NavAgent("models/glam-tiny", {"agent": "glam"})   # habitat.Agent interface
    agent.reset(); action = agent.act(observations)

    sim = glam.Sim(split="val", count=4, seed=0)    # the episodes `glam eval` runs
    hard = glam.Sim(split="val", count=4, seed=0, homes="hard")   # or the hard homes
    obs = sim.reset(0); obs = sim.step("move_forward"); sim.metrics()

    m = glam.Memory(voxel_size=0.1, d_f=32); m.observe(observations, step=0)
    m.save("memory.bin"); glam.Memory.load("memory.bin"); m.render("memory.png")

Engine errors raise ValueError (bad values, shapes, files), TypeError (wrong dtype) or
KeyError (a missing observation key), with the engine's message naming the array.

Observations (what `NavAgent.act` and `Memory.observe` take, and `Sim` returns)
-----------------------------------------------------------------------------
V views (the built-in rig has four: front, left, back, right), each H x W pixels.

| key | dtype, shape | meaning |
|---|---|---|
| pose | float32 [3] | robot x, y (metres) and yaw (radians, counter-clockwise from +x) in the episode's map frame; the map frame is z up, the floor at z = 0 |
| depth | float32 [V, H, W] | metres along the camera's optical axis (z), 0 or NaN where nothing was measured |
| intrinsics | float32 [V, 4] | fx, fy, cx, cy in pixels |
| camera_to_robot | float32 [V, 4, 4] | each camera's pose in the robot frame (row-major homogeneous). Robot frame: x forward, y left, z up, origin on the floor under the robot. Camera frame: OpenCV, x right, y down, z forward |
| features | float32 [V, ceil(H/s), ceil(W/s), D_f] | visual features per cell of s x s pixels (s = feature_stride), from the deployment's encoder |
| feature_stride | int (default 1) | s: 1 for per-pixel features, 14 or 16 for a ViT's patches |
| detections | list of dicts (optional) | {"view": int, "category": str, "confidence": float, and "mask": bool [H, W] or "pixels": row-major pixel indices} |
| goal | str | the goal category (NavAgent only) |
| goal_feature | float32 [D_f] | the goal text's feature from the same encoder (NavAgent only) |
| collided | bool (optional) | the last forward step was blocked |
| rgb | uint8 [V, H, W, 3] (optional) | colour images (the agent does not need them) |

`Sim` also returns `step`, `done` and `instances` (uint32 [V, H, W], the simulator's object ids).

A pixel (u, v) with depth z sees the camera-frame point ((u - cx) z / fx, (v - cy) z / fy, z);
the world point is robot_to_world * camera_to_robot * that point, where robot_to_world is the
rotation by yaw about z and the translation (x, y, 0). Worked example: the built-in front camera
sits 0.88 m above the floor looking along the robot's x axis, so its camera_to_robot maps camera
z (forward) to robot x, camera x (right) to robot -y and camera y (down) to robot -z:

    [[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0.88], [0, 0, 0, 1]]

With the robot at pose (2, 1, pi/2) (facing +y), a pixel at the image centre with depth 3 m is
the camera point (0, 0, 3), the robot point (3, 0, 0.88) and the world point (2, 4, 0.88).

Actions are Habitat's names: "move_forward", "turn_left", "turn_right", "stop".
"""
from ._glam import Context, Memory, NavAgent, Predictor, Sim, __version__

__all__ = ["Predictor", "Context", "Memory", "NavAgent", "Sim", "__version__"]
