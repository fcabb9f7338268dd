#!/usr/bin/env python3
"""The training's batched query read (python/glam_ref/query_read.py) against two readings of
`transformers` itself, on the GLaM fixture models (qwen3_5 and qwen3 backbones) and the shipped
glam-tiny: its outputs against `GlamModel.predict` (each query alone after a copy of the cache),
and its gradients against the batch read as one sequence per query (the cache copied per query).
Needs scripts/requirements.txt:

    python scripts/check_query_read.py
"""
from __future__ import annotations

import sys
from pathlib import Path

import torch
from safetensors.torch import load_file

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "python"))
from glam_ref.export import load_model_dir  # noqa: E402
from glam_ref.model import SAMPLE_KEYS, split_batch  # noqa: E402
from glam_ref.train import batch_forward  # noqa: E402

CASES = [(ROOT / "tests/fixtures/glam-qwen3_5", ROOT / "tests/fixtures/glam_cases/glam-qwen3_5.batch.in.safetensors"),
         (ROOT / "tests/fixtures/glam-qwen3", ROOT / "tests/fixtures/glam_cases/glam-qwen3.batch.in.safetensors"),
         (ROOT / "models/glam-tiny", ROOT / "models/glam-tiny/example.in.safetensors")]


def copied_cache_forward(model, batch: dict) -> dict:
    """The batch read through `transformers` as B*M one-token sequences over copies of the cache."""
    nb = batch["map_features"].shape[0]
    samples = [{k: batch[k][b] for k in SAMPLE_KEYS if k in batch} for b in range(nb)]
    lays = [model.layout(s) for s in samples]
    ctxs = [model.context_embeddings(s, lay) for s, lay in zip(samples, lays)]
    tmax = max(c.shape[0] for c in ctxs)
    embeds = ctxs[0].new_zeros(nb, tmax, model.hidden)
    positions = torch.zeros(3, nb, tmax, dtype=torch.long)
    mask = torch.zeros(nb, tmax, dtype=torch.long)
    for b, (c, lay) in enumerate(zip(ctxs, lays)):
        embeds[b, tmax - c.shape[0]:], positions[:, b, tmax - c.shape[0]:] = c, lay.positions
        mask[b, tmax - c.shape[0]:] = 1
    cache = model.backbone(inputs_embeds=embeds, position_ids=positions, attention_mask=mask,
                           use_cache=True).past_key_values
    toks, poss = zip(*[(torch.cat([v, w]), torch.cat([vp, wp], dim=1))
                       for v, vp, w, wp in (model.query_tokens(s, lay) for s, lay in zip(samples, lays))])
    m = toks[0].shape[0]
    cache.reorder_cache(torch.arange(nb).repeat_interleave(m))
    for layer in cache.layers:
        if hasattr(layer, "recurrent_states"):
            layer.update_recurrent_state = lambda states, state_idx=0, **kw: states
    qmask = torch.cat([mask.repeat_interleave(m, dim=0), torch.ones(nb * m, 1, dtype=torch.long)], dim=1)
    read = model.backbone(inputs_embeds=torch.cat(toks)[:, None], position_ids=torch.cat(poss, dim=1)[:, :, None],
                          attention_mask=qmask, past_key_values=cache, use_cache=True)
    h = read.last_hidden_state[:, 0].reshape(nb, m, model.hidden)
    f, qn = batch["query_coords"].shape[1], batch["query_coords"].shape[2]
    return {"future_map": model.map_head(h[:, : f * qn]).reshape(nb, f, qn, -1),
            "waypoint_latents": model.waypoint_head(h[:, f * qn:])}


def scaled(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a - b).abs().max()) / max(1e-12, float(b.abs().max()))


def main() -> None:
    torch.manual_seed(0)
    worst = {"outputs": 0.0, "gradients": 0.0}
    for model_dir, case in CASES:
        model = load_model_dir(model_dir)
        batch = {k: v for k, v in load_file(case).items() if k in SAMPLE_KEYS}
        with torch.no_grad():
            fast = batch_forward(model, batch)
            want = [model.predict(split_batch(batch, b)[0]) for b in range(batch["map_features"].shape[0])]
        value = max(scaled(fast[k], torch.stack([w[k] for w in want]))
                    for k in ("future_map", "waypoint_latents"))
        weights = {k: torch.randn_like(v) for k, v in fast.items()}
        grads = []
        for forward in (batch_forward, copied_cache_forward):
            model.zero_grad()
            out = forward(model, batch)
            sum((out[k] * weights[k]).sum() for k in out).backward()
            grads.append({n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None})
        if set(grads[0]) != set(grads[1]):
            raise SystemExit(f"{model_dir}: gradients reach other tensors: {set(grads[0]) ^ set(grads[1])}")
        # Over all parameters at once: a tensor whose gradient cancels to almost nothing (A_log)
        # has a large relative error in either reading.
        flat = [torch.cat([g[n].flatten() for n in sorted(g)]) for g in grads]
        grad = float((flat[0] - flat[1]).norm() / flat[1].norm())
        print(f"{model_dir.name}: outputs vs predict {value:.2e}, gradients vs the copied cache {grad:.2e} "
              f"(relative norm over {len(grads[1])} tensors)")
        worst = {"outputs": max(worst["outputs"], value), "gradients": max(worst["gradients"], grad)}
    # The random fixture's weights (large, far from trained) amplify rounding through the chunked
    # delta rule's backward: there the two readings differ by 4e-5 to 7e-5 (by the seed), on glam-tiny by 2e-7.
    bounds = {"outputs": 1e-5, "gradients": 1e-4}
    print(f"worst {worst} (bounds {bounds})")
    if any(worst[k] > bounds[k] for k in bounds):
        raise SystemExit("the batched query read differs from transformers' reading")


if __name__ == "__main__":
    main()
