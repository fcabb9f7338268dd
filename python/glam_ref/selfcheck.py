"""Self-checks of the reference's query reading (docs/glam-model.md, "Query reading").

(a) a query's prediction does not depend on the other queries: permuting the queries of each step,
    or asking a query alone, gives the same numbers (to 1e-6, relative for values above 1);
(b) padded map slots (and padded goal tokens) have no effect, whatever they hold;
(c) the cached single-token read equals running `context + query` as one causal sequence and
    taking the last position (to 1e-5 relative): this validates the use of the cache.

Run: PYTHONPATH=python python -m glam_ref.selfcheck MODEL_DIR CASE.in.safetensors
"""
from __future__ import annotations

import sys

import torch

from .model import GlamModel, split_batch

OUT_KEYS = ("future_map", "waypoint_latents", "waypoints")


def _scaled(diff: torch.Tensor, ref: torch.Tensor) -> float:
    """max |diff| / max(1, max |ref|): an absolute tolerance for values of order one, relative beyond.
    (The heads run on [F*Q, hidden] at once, so asking fewer queries changes the matmul shape and
    may move results by an ulp or two.)"""
    return float(diff.abs().max()) / max(1.0, float(ref.abs().max()))


def _max_diff(a: dict, b: dict, keys=OUT_KEYS) -> float:
    return max(_scaled(a[k] - b[k], b[k]) for k in keys)


def check_query_independence(model: GlamModel, s: dict, gen: torch.Generator, tol: float = 1e-6) -> float:
    full = model.predict(s)
    qc = s["query_coords"]
    f, qn = qc.shape[0], qc.shape[1]
    worst = 0.0
    perm = torch.stack([torch.randperm(qn, generator=gen) for _ in range(f)])  # [F, Q]
    sp = dict(s, query_coords=torch.stack([qc[i, perm[i]] for i in range(f)]))
    out = model.predict(sp)
    want = torch.stack([full["future_map"][i, perm[i]] for i in range(f)])
    worst = max(worst, _scaled(out["future_map"] - want, want),
                _max_diff(out, full, ("waypoint_latents", "waypoints")))
    for q in range(qn):
        sa = dict(s, query_coords=qc[:, q:q + 1].clone())
        out = model.predict(sa)
        worst = max(worst, _scaled(out["future_map"][:, 0] - full["future_map"][:, q], full["future_map"]),
                    _max_diff(out, full, ("waypoint_latents", "waypoints")))
    assert worst <= tol, f"(a) query independence: max difference {worst:.3g} > {tol}"
    return worst


def check_padding(model: GlamModel, s: dict, gen: torch.Generator, tol: float = 1e-6) -> float:
    base = model.predict(s)
    sp = dict(s)
    pad = s["map_mask"] == 0
    feats = s["map_features"].clone()
    feats[pad] = 100.0 * torch.randn(int(pad.sum()), feats.shape[1], generator=gen)
    coords = s["map_coords"].clone()
    lim = model.cfg.max_abs_coord
    coords[pad] = torch.randint(-lim, lim + 1, (int(pad.sum()), 3), generator=gen, dtype=coords.dtype)
    sp["map_features"], sp["map_coords"] = feats, coords
    if s.get("goal_mask") is not None:
        gpad = s["goal_mask"] == 0
        ids = s["goal_ids"].clone()
        ids[gpad] = torch.randint(0, model.text_config.vocab_size, (int(gpad.sum()),), generator=gen)
        sp["goal_ids"] = ids
    worst = _max_diff(model.predict(sp), base)
    assert worst <= tol, f"(b) padding: max difference {worst:.3g} > {tol}"
    return worst


def check_cache_vs_full(model: GlamModel, s: dict, rtol: float = 1e-5) -> float:
    a = model.predict(s)
    b = model.predict_full_sequence(s)
    worst = 0.0
    for k in ("future_map", "waypoint_latents"):
        rel = float((a[k] - b[k]).abs().max() / b[k].abs().max().clamp_min(1e-30))
        worst = max(worst, rel)
    assert worst <= rtol, f"(c) cached read vs full sequence: relative difference {worst:.3g} > {rtol}"
    return worst


def run_all(model: GlamModel, batch: dict, seed: int = 7, label: str = "") -> None:
    gen = torch.Generator().manual_seed(seed)
    nb = batch["map_features"].shape[0]
    a = b = c = 0.0
    for i in range(nb):
        s, _ = split_batch(batch, i)
        a = max(a, check_query_independence(model, s, gen))
        if bool((s["map_mask"] == 0).any()) or (s.get("goal_mask") is not None and bool((s["goal_mask"] == 0).any())):
            b = max(b, check_padding(model, s, gen))
        c = max(c, check_cache_vs_full(model, s))
    print(f"selfcheck {label}: (a) query independence max diff {a:.2e}; (b) padding max diff {b:.2e}; "
          f"(c) cache vs full sequence max rel diff {c:.2e}: ok")


def main(argv):
    from safetensors.torch import load_file

    from .export import load_model_dir

    torch.set_num_threads(2)
    model = load_model_dir(argv[1])
    run_all(model, load_file(argv[2]), label=argv[1])


if __name__ == "__main__":
    main(sys.argv)
