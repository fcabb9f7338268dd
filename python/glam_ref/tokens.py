"""Token order (docs/glam-model.md, "Token order"), both versions: a version-2 token differs in its
inputs (its cell), not in its order or position rule.

Everything here is index bookkeeping; the embeddings themselves are built in model.py.
Positions are 3-row integer tensors `[3, T]` (rows x, y, z; text-like tokens use (p, p, p)).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch


def select_tokens(coords, valid, limit: int | None = None) -> torch.Tensor:
    """Slot indices of the valid slots, nearest first.

    Sort key: squared distance x^2 + y^2 + z^2 ascending, then (x, y, z) lexicographically, then
    the slot index. Only slots with `valid` set take part; the first `limit` entries are kept
    (all when `limit` is None). Returns an int64 tensor of indices into `coords`.
    """
    coords = torch.as_tensor(coords).to(torch.int64).reshape(-1, 3)
    valid = torch.as_tensor(valid).reshape(-1).to(torch.bool)
    if valid.shape[0] != coords.shape[0]:
        raise ValueError(f"select_tokens: valid has {valid.shape[0]} slots, coords {coords.shape[0]}")
    rows = coords.tolist()
    keys = []
    for i, (x, y, z) in enumerate(rows):
        if valid[i]:
            keys.append((x * x + y * y + z * z, x, y, z, i))
    keys.sort()
    order = [k[-1] for k in keys]
    if limit is not None:
        if limit < 0:
            raise ValueError(f"select_tokens: limit must be >= 0, found {limit}")
        order = order[:limit]
    return torch.tensor(order, dtype=torch.int64)


def text_positions(start: int, count: int) -> torch.Tensor:
    """Rows (p, p, p) for p = start .. start+count-1, as `[3, count]`."""
    p = torch.arange(start, start + count, dtype=torch.int64)
    return p[None].expand(3, -1).clone()


@dataclass
class ContextLayout:
    """Which inputs make the context, in order, and their positions.

    goal_ids     [G']       valid goal ids in their given order
    map_slots    [M]        slot indices h*N + i of the map tokens, in context order
    map_steps    [M]        history step h of each map token
    positions    [3, T]     T = G' + 1 + M: goal tokens, then the pose token, then map tokens
    p0           int        G' + 1, the first position after the pose token
    """

    goal_ids: torch.Tensor
    map_slots: torch.Tensor
    map_steps: torch.Tensor
    positions: torch.Tensor
    p0: int

    @property
    def num_goal(self) -> int:
        return int(self.goal_ids.shape[0])

    @property
    def length(self) -> int:
        return int(self.positions.shape[1])


def context_layout(map_coords, map_mask, goal_ids, goal_mask, h: int, n: int) -> ContextLayout:
    """Items 1-3 of the token order: goal tokens, the pose token, the map tokens of steps 0..H-1."""
    map_coords = torch.as_tensor(map_coords).to(torch.int64).reshape(-1, 3)
    map_mask = torch.as_tensor(map_mask).reshape(-1).to(torch.bool)
    if map_coords.shape[0] != h * n:
        raise ValueError(f"map_coords: expected {h * n} slots (H*N), found {map_coords.shape[0]}")
    goal_ids = torch.as_tensor(goal_ids).to(torch.int64).reshape(-1)
    if goal_mask is None:
        goal_valid = torch.ones_like(goal_ids, dtype=torch.bool)
    else:
        goal_valid = torch.as_tensor(goal_mask).reshape(-1).to(torch.bool)
    goals = goal_ids[goal_valid]
    g = int(goals.shape[0])
    p0 = g + 1

    slots, steps = [], []
    for step in range(h):
        lo = step * n
        local = select_tokens(map_coords[lo:lo + n], map_mask[lo:lo + n])
        slots.append(local + lo)
        steps.append(torch.full_like(local, step))
    map_slots = torch.cat(slots) if slots else torch.zeros(0, dtype=torch.int64)
    map_steps = torch.cat(steps) if steps else torch.zeros(0, dtype=torch.int64)

    pos_map = (map_coords[map_slots] + p0).T  # [3, M]
    positions = torch.cat([text_positions(0, g), text_positions(g, 1), pos_map], dim=1)
    return ContextLayout(goals, map_slots, map_steps, positions, p0)


def visual_query_positions(query_coords, p0: int) -> torch.Tensor:
    """Item 4: query (f, q) at (P0 + qx, P0 + qy, P0 + qz). `[F, Q, 3]` -> `[3, F, Q]`."""
    qc = torch.as_tensor(query_coords).to(torch.int64)
    if qc.ndim != 3 or qc.shape[-1] != 3:
        raise ValueError(f"query_coords: expected [F, Q, 3], found {list(qc.shape)}")
    return (qc + p0).permute(2, 0, 1).contiguous()


def waypoint_query_positions(f: int, p0: int) -> torch.Tensor:
    """Item 5: waypoint query f at (P0 + f, P0 + f, P0 + f). `[3, F]`."""
    return text_positions(p0, f)
