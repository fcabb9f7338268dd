"""Waypoint latents (paper eq. 3-4): encoder phi, decoder rho, normalisation and decoding."""
from __future__ import annotations

import torch
from torch import nn


def make_encoder(d_a: int, d_w: int) -> nn.Sequential:
    """phi: Linear(4, d_a) -> SiLU -> Linear(d_a, D_w) -> LayerNorm(D_w, eps 1e-5).

    State-dict names: 0.weight, 0.bias, 2.weight, 2.bias, 3.weight, 3.bias.
    """
    return nn.Sequential(nn.Linear(4, d_a), nn.SiLU(), nn.Linear(d_a, d_w), nn.LayerNorm(d_w, eps=1e-5))


def make_decoder(d_w: int, d_a: int) -> nn.Sequential:
    """rho: Linear(D_w, d_a) -> SiLU -> Linear(d_a, 4). Names: 0.weight, 0.bias, 2.weight, 2.bias."""
    return nn.Sequential(nn.Linear(d_w, d_a), nn.SiLU(), nn.Linear(d_a, 4))


def normalize(waypoints: torch.Tensor, s_x: float, s_y: float) -> torch.Tensor:
    """u* = [clip(dx/s_x, -1, 1), clip(dy/s_y, -1, 1), sin dθ, cos dθ] of `[..., 3]` -> `[..., 4]`."""
    dx, dy, dth = waypoints.unbind(-1)
    return torch.stack([
        (dx / s_x).clamp(-1.0, 1.0),
        (dy / s_y).clamp(-1.0, 1.0),
        torch.sin(dth),
        torch.cos(dth),
    ], dim=-1)


def decode(u: torch.Tensor, s_x: float, s_y: float) -> torch.Tensor:
    """(u0 * s_x, u1 * s_y, atan2(u2, u3)) of `[..., 4]` -> `[..., 3]`."""
    return torch.stack([u[..., 0] * s_x, u[..., 1] * s_y, torch.atan2(u[..., 2], u[..., 3])], dim=-1)


def wrap_angle(a: torch.Tensor) -> torch.Tensor:
    """Angle wrapped to [-pi, pi] (atan2(sin a, cos a))."""
    return torch.atan2(torch.sin(a), torch.cos(a))
