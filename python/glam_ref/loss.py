"""Masked MSE (paper eq. 6) and the scores of docs/glam-model.md, "Scores".

Scores are computed in float64 from the model's float32 outputs; an undefined term is `None`
here and NaN (with its has_* flag 0) in output files.
"""
from __future__ import annotations

import math

import torch

from .waypoint import normalize, wrap_angle


def masked_mse(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> float | None:
    """sum_l m_l ||pred_l - target_l||^2 / (d * sum_l m_l) over rows l of `[L, d]`; None if sum m = 0."""
    d = pred.shape[-1]
    pred = pred.reshape(-1, d).double()
    target = target.reshape(-1, d).double()
    m = mask.reshape(-1).double()
    total = float(m.sum())
    if total <= 0:
        return None
    err = ((pred - target) ** 2).sum(-1)
    return float((m * err).sum() / (d * total))


def scores(out: dict, targets: dict, cfg, encoder: torch.nn.Module) -> dict:
    """Scores of one sample.

    out:     future_map [F, Q, D_f], waypoint_latents [F, D_w], waypoints [F, 3]
    targets: target_map [F, Q, D_f], target_mask [F, Q], target_waypoints [F, 3], waypoint_mask [F]
    """
    tmap = targets["target_map"].float()
    tmask = targets["target_mask"].to(torch.bool)
    twp = targets["target_waypoints"].float()
    wmask = targets["waypoint_mask"].to(torch.bool)

    loss_map = masked_mse(out["future_map"], tmap, tmask)
    with torch.no_grad():
        latent_target = encoder(normalize(twp, cfg.s_x, cfg.s_y))
    loss_wp = masked_mse(out["waypoint_latents"], latent_target, wmask)

    terms = []
    if loss_map is not None:
        terms.append(cfg.lambda_v * loss_map)
    if loss_wp is not None:
        terms.append(cfg.lambda_w * loss_wp)
    loss = sum(terms) if terms else None

    trans = head = None
    if bool(wmask.any()):
        p = out["waypoints"][wmask].double()
        t = twp[wmask].double()
        trans = float(torch.linalg.vector_norm(p[:, :2] - t[:, :2], dim=-1).mean())
        head = float(wrap_angle(p[:, 2] - t[:, 2]).abs().mean() * (180.0 / math.pi))

    return {
        "loss_map": loss_map,
        "loss_waypoint": loss_wp,
        "loss": loss,
        "has_map_target": loss_map is not None,
        "has_waypoint_target": loss_wp is not None,
        "translation_error_m": trans,
        "heading_error_deg": head,
    }


SCORE_FLOATS = ("loss_map", "loss_waypoint", "loss", "translation_error_m", "heading_error_deg")
SCORE_FLAGS = ("has_map_target", "has_waypoint_target")


def scores_to_tensors(per_sample: list[dict]) -> dict:
    """Stack per-sample scores: f32 `[B]` with NaN for None, u8 `[B]` flags."""
    res = {}
    for k in SCORE_FLOATS:
        res[k] = torch.tensor([math.nan if s[k] is None else s[k] for s in per_sample], dtype=torch.float32)
    for k in SCORE_FLAGS:
        res[k] = torch.tensor([1 if s[k] else 0 for s in per_sample], dtype=torch.uint8)
    return res
