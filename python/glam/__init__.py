"""The GLaM engine from Python.

    import glam
    p = glam.Predictor("models/glam-tiny", backend="auto")     # "cpu", "gpu" or "auto"; precision="bf16"
    out = p.predict(inputs)          # dict of numpy arrays, the names of `glam predict`
    ctx = p.context(sample)          # one sample's context, run once ...
    more = ctx.read(query_coords)    # ... read with any number of query sets [F, Q, 3]

    agent = glam.NavAgent("models/glam-tiny", {"agent": "glam"})   # habitat.Agent interface
    agent.reset(); action = agent.act(observations)
    agent.config(); agent.state(); agent.timings()   # settings, mode and subgoal, ms per step

    sim = glam.Sim(split="val", count=4, seed=0)    # the episodes `glam eval` runs
    hard = glam.Sim(split="val", count=4, seed=0, homes="hard")   # or the hard homes
    obs = sim.reset(0); obs = sim.step("move_forward"); sim.metrics()
    sim.categories()                 # instance id -> category of the current scene

    env = glam.SimEnv(split="val", count=4)       # a gymnasium.Env (needs gymnasium)
    obs, info = env.reset(seed=0); obs, reward, terminated, truncated, info = env.step(0)

    glam.cli(["eval", "--agent", "frontier", "--out", "runs/x"])   # any glam command, in this process
    import glam.cluster                # glam eval / record / score over Ray (docs/cluster.md)

    enc = glam.Encoder("siglip2-base-patch16-224", backend="auto")   # a SigLIP / SigLIP 2 / CLIP directory
    out = enc.encode_images(rgb)     # uint8 [N, H, W, 3] -> {"embeds": [N, D], "patches": [N, G, G, D]}
    text = enc.encode_text(["a chair"])   # [1, D], the same space
    agent = glam.NavAgent(None, {"agent": "retrieval", "features": "siglip:siglip2-base-patch16-224"})

    m = glam.Memory(voxel_size=0.1, d_f=32); m.observe(observations, step=0)
    m.save("memory.bin"); glam.Memory.load("memory.bin"); m.render("memory.png")

Engine errors raise ValueError (bad values, shapes, files), TypeError (wrong dtype) or
KeyError (a missing observation key), with the engine's message naming the array.

NavAgent config
---------------
`glam.NavAgent(model_dir, config)`: `config` is a dict of these keys, all optional. An unknown
key, a value of the wrong type or out of its domain raises ValueError naming the key.
`agent.config()` returns the effective values (the defaults are glam::nav::AgentConfig's).

| key | type, domain | default | meaning |
|---|---|---|---|
| agent | str | glam | glam, glam-waypoints, glam-map (these need model_dir), frontier, vlfm, retrieval |
| backend | str | auto | cpu, gpu or auto: where the model runs |
| precision | str | f32 | f32 or bf16: how the CPU path's linear layers multiply (bf16 is a CPU path: auto then picks the CPU) |
| max_range | float > 0 | 10.0 | metres of depth fused into the memory |
| features | str | provided | provided (each observation brings `features` and the first its `goal_feature`), or siglip:DIR / clip:DIR: the agent runs that encoder on the observations' `rgb` and on the goal text, on `backend` (D_f is the encoder's; a model must have been trained on it) |
| replan_every | int >= 1 | 10 | ask the explorer for a new subgoal at least this often (steps) |
| history_every | int >= 1 | 5 | record map tokens into the model's history every this many steps |
| stop_radius | float > 0 | 0.95 | STOP within this distance (m) of the nearest point seen on the verified goal, with it in view |
| verify_confidence | float in [0, 1] | 0.5 | a goal landmark counts as verified from this confidence ... |
| verify_observations | int >= 1 | 2 | ... and this many observations; STOP needs the goal's label from this many viewpoints within confirm_range |
| confirm_range | float > 0 | 2.0 | the close range (m from the goal's nearest point seen) of the viewpoints that confirm it before STOP |
| check_similarity | float in [-1, 1] | 0.6 | the feature check: a goal landmark's feature needs this cosine with the goal's text, and to be nearer it than any other category's (those the detector names and the goal's look-alikes) ... |
| look_alike_margin | float >= 0 | 0.15 | ... except where a look-alike's text is nearer by at most this: then it is neither verified nor given up on until seen as the goal from close ... |
| look_alike_votes | int >= 1 | 3 | ... from this many sides of it (45-degree sectors) ... |
| look_alike_per_vote | float >= 0 | 0.15 | ... and one more side per this much margin |
| keep_confidence | float in [0, 1] | 0.25 | a verified landmark stays the target while its confidence is at least this |
| cell | float > 0 | 0.1 | the planning grid's cell (m), onto which the memory's voxels are projected |
| body | [low, high], 0 <= low < high | [0.1, 1.5] | the robot's height band (m): what is in it blocks the planning grid |
| radius | float >= 0 | 0.18 | the robot's radius (m), by which obstacles are inflated |
| min_frontier_cells | int >= 1 | 4 | frontiers of fewer cells are ignored |
| eye_height | float > 0 | 0.88 | the camera height (m) from which viewpoints of the goal are checked for line of sight |
| blocked_steps | int >= 0 | 40 | what a forward step collided with stays blocked this many steps (0: never), twice as long when it comes back |
| turn_limit | int >= 1 | 12 | turns in a row without moving after which the spot is given up |
| revisit_distance | float >= 0 | 2.0 | with no frontier left, places this far (m) from everywhere stood on are gone to |
| candidate_margin | float | 0.0 | glam's one choice: a retrieved candidate scores its retrieval score plus this ... |
| waypoint_weight | float >= 0 | 0.25 | ... a frontier the predicted map's cosine with the goal, less this per metre from the last predicted waypoint ... |
| path_weight | float >= 0 | 0.0 | ... and both this per metre of path |
| switch_margin | float >= 0 | 0.0 | ... and another option must beat the subgoal chosen last by this to replace it |
| query_radius | float > 0 | 1.0 | how far (m) from a frontier's target what going there reveals is taken (oracle-map) |
| query_decay | float >= 0 | 0.0 | what a revealed voxel's match to the goal loses per metre from the target (oracle-map-best) |
| place_spacing | float >= 0 | 0.0 | glam's one choice: above 0, asked at a lattice of places this far apart (m) around the frontiers instead of their targets ... |
| place_reach | float > 0 | 8.0 | ... a frontier owning the lattice's places within this (m) of its target ... |
| place_weight | float >= 0 | 0.0 | ... each place's score less this per metre from the frontier's target; the best place's counts |
| place_score | "cosine", "dot" or "expected" | cosine | ... a place's feature scoring its cosine with the goal's text, its dot product with the goal's unit text feature (0 where nothing is to reveal), or that less (1 - its norm) (-1 where nothing is) |

`agent.state()` (after a step): `mode` (start, explore, approach, revisit, look or stop),
`subgoal` ([x, y] or None), `verified` (None, or the goal landmark: id, category, centroid,
confidence, observations), `frontiers` ([x, y] each, from the latest replanning).
`agent.timings()`: features_ms, memory_ms, predictor_ms, planner_ms (ms per step, averaged
over the episode's steps so far) and `steps`.

Observations (what `NavAgent.act` and `Memory.observe` take, and `Sim` returns)
-----------------------------------------------------------------------------
V views (the built-in rig has four: front, left, back, right), each H x W pixels.

| key | dtype, shape | meaning |
|---|---|---|
| pose | float32 [3] | robot x, y (metres) and yaw (radians, counter-clockwise from +x) in the episode's map frame; the map frame is z up, the floor at z = 0 |
| depth | float32 [V, H, W] | metres along the camera's optical axis (z), 0 or NaN where nothing was measured |
| intrinsics | float32 [V, 4] | fx, fy, cx, cy in pixels |
| camera_to_robot | float32 [V, 4, 4] | each camera's pose in the robot frame (row-major homogeneous). Robot frame: x forward, y left, z up, origin on the floor under the robot. Camera frame: OpenCV, x right, y down, z forward |
| features | float32 [V, ceil(H/s), ceil(W/s), D_f] | visual features per cell of s x s pixels (s = feature_stride), from the deployment's encoder (not given to an agent that runs its own, config features siglip:DIR / clip:DIR); copied once per step into the engine (which keeps its own), a memcpy per view when the array is C-contiguous |
| feature_stride | int (default 1) | s: 1 for per-pixel features, 14 or 16 for a ViT's patches |
| detections | list of dicts (optional) | {"view": int, "category": str, "confidence": float, and "mask": bool [H, W] or "pixels": row-major pixel indices}; a category names the goal when it equals the goal ignoring case (equal, or equal after Unicode lowercasing: "Chair" is the goal "chair") |
| goal | str | the goal category (NavAgent only), matched to detections ignoring case as above; the text itself is what the model's tokenizer reads |
| goal_feature | float32 [D_f] | the goal text's feature from the same encoder (NavAgent only; not with an encoder of its own) |
| collided | bool (optional) | the last forward step was blocked |
| step | int >= 0 (optional, default 0) | the observation's index in the episode: 0 after a reset, one more per action, as `Sim` returns it; the agent counts its own steps and does not need it |
| rgb | uint8 [V, H, W, 3] (optional) | colour images: needed by an agent that runs its own encoder, not read otherwise |

`Sim` also returns `done` and `instances` (uint32 [V, H, W], the simulator's instance ids; 0 is
nothing, `sim.categories()` names the others). Its detections' categories are lowercase.

A pixel (u, v) with depth z sees the camera-frame point ((u - cx) z / fx, (v - cy) z / fy, z);
the world point is robot_to_world * camera_to_robot * that point, where robot_to_world is the
rotation by yaw about z and the translation (x, y, 0). Worked example: the built-in front camera
sits 0.88 m above the floor looking along the robot's x axis, so its camera_to_robot maps camera
z (forward) to robot x, camera x (right) to robot -y and camera y (down) to robot -z:

    [[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0.88], [0, 0, 0, 1]]

With the robot at pose (2, 1, pi/2) (facing +y), a pixel at the image centre with depth 3 m is
the camera point (0, 0, 3), the robot point (3, 0, 0.88) and the world point (2, 4, 0.88).

Actions are Habitat's names: "move_forward", "turn_left", "turn_right", "stop" (`glam.ACTIONS`,
in this order).

gymnasium
---------
`glam.SimEnv(sim=None, **sim_args)` is the built-in simulator as a `gymnasium.Env` (`sim_args`
are `glam.Sim`'s). Only `glam.SimEnv` needs gymnasium, imported when it is first used: `import
glam` works without it.

- action_space: Discrete(4), the index into glam.ACTIONS (0 move_forward, 1 turn_left,
  2 turn_right, 3 stop); an action name is taken too.
- observation_space: a Dict of Box spaces of the observation dict's arrays at the rig's shapes
  (`sim.rig()`): pose, depth, rgb, instances, intrinsics, camera_to_robot, features (stride 1),
  goal_feature. The dict's other keys (goal, detections, collided, step, feature_stride, done)
  come in `info`, so `agent.act({**obs, **info})` takes what the env gives.
- reset(seed=None, options=None) -> (obs, info): episode `options["episode"]` if given, else one
  drawn from the env's np_random (seeded by `seed`); info["episode"] is its index.
- step(action) -> (obs, reward, terminated, truncated, info): terminated after STOP, truncated
  when the step budget (`sim.max_steps`) is spent; reward 1.0 on a successful STOP, else 0.0;
  info["metrics"] is `sim.metrics()`.
"""
from ._glam import Context, Encoder, Memory, NavAgent, Predictor, Sim, __version__, cli

#: The actions, in the order of `SimEnv`'s action indices.
ACTIONS = ("move_forward", "turn_left", "turn_right", "stop")

# Not SimEnv: `from glam import *` would then need gymnasium.
__all__ = ["Predictor", "Context", "Encoder", "Memory", "NavAgent", "Sim", "ACTIONS", "cli", "__version__"]


def __getattr__(name: str):
    # SimEnv is imported on first use: it needs gymnasium, which `import glam` does not.
    if name == "SimEnv":
        from .env import SimEnv

        return SimEnv
    raise AttributeError(f"module 'glam' has no attribute {name!r}")
