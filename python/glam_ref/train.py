"""Training GLaM on the shards of `glam slice` (paper, "Model Training Paradigm").

Two stages. First the waypoint encoder phi and decoder rho are pretrained together on the
reconstruction of normalised training waypoints and frozen. Then the world model (backbone,
input projections, history embedding, queries, heads) is trained with the masked losses of
paper eq. 5, with AdamW, linear warm-up then cosine decay, gradient clipping, a seed, and a
budget of optimiser steps with a checkpoint (resumed from) and a validation loss every so many.

Queries are read exactly as `GlamModel.predict` and the Rust engine read them: the context runs
once with a cache, then every query token is fed alone with that cache (here the cache is
expanded along the batch so that all queries of all samples read in one call, which is the same
function, differentiable). A batch of samples runs as one left-padded context: padded tokens are
zeroed before every Gated DeltaNet layer and masked in attention, so they change nothing.
"""
from __future__ import annotations

import functools
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from safetensors import safe_open
from safetensors.torch import load_file

from .model import SAMPLE_KEYS, TARGET_KEYS, GlamModel
from .query_read import read_queries
from .waypoint import normalize

KEYS = SAMPLE_KEYS + TARGET_KEYS
# Only a version-2 model's samples have cells.
OPTIONAL_KEYS = ("map_cells",)


# ---- data ----------------------------------------------------------------------------------
def load_split(samples_dirs: str | Path | list, split: str) -> dict:
    """Every sample of one split of one or more `glam slice` folders, concatenated in order."""
    dirs = [samples_dirs] if isinstance(samples_dirs, (str, Path)) else samples_dirs
    paths = []
    for samples_dir in map(Path, dirs):
        manifest = json.loads((samples_dir / "manifest.json").read_text())
        if split not in manifest["splits"]:
            raise ValueError(f"{samples_dir / 'manifest.json'}: no split {split!r} (has {sorted(manifest['splits'])})")
        # The manifest names shards as the slicer saw them; the layout <split>/interval-<d>/<shard>
        # finds them wherever the folder is now.
        paths += [samples_dir.joinpath(*Path(shard).parts[-3:]) for shard in manifest["splits"][split]["shards"]]
    rows, keys = [], None
    for path in paths:
        with safe_open(path, "pt") as f:
            missing = [k for k in KEYS if k not in f.keys() and k not in OPTIONAL_KEYS]
            if missing:
                raise ValueError(f"{path}: missing tensor {missing[0]}")
            has = [k for k in KEYS if k in f.keys()]
            if keys is not None and has != keys:
                raise ValueError(f"{path}: tensors {has}, expected {keys} like {paths[0]}")
            keys = has
            rows.append(f.get_slice(KEYS[0]).get_shape()[0])
    if not paths:
        raise ValueError(f"{', '.join(map(str, dirs))}: split {split!r} has no shards")
    # Filled shard by shard: holding every shard and their concatenation at once would take
    # twice the split's size in memory, more than the machine has for the hard data with DAgger's.
    out, start = None, 0
    for path, n in zip(paths, rows):
        t = load_file(path)
        if out is None:
            out = {k: torch.empty((sum(rows), *t[k].shape[1:]), dtype=t[k].dtype) for k in keys}
        for k in keys:
            if t[k].shape != (n, *out[k].shape[1:]) or t[k].dtype != out[k].dtype:
                raise ValueError(f"{path}: tensor {k} is {t[k].dtype} {list(t[k].shape)}, expected "
                                 f"{out[k].dtype} {[n, *out[k].shape[1:]]} like {paths[0]}")
            out[k][start:start + n] = t[k]
        start += n
    return out


def take(data: dict, idx) -> dict:
    return {k: v[idx] for k, v in data.items()}


def count(data: dict) -> int:
    return data["map_features"].shape[0]


# ---- the forward of a batch ----------------------------------------------------------------
def batch_forward(model: GlamModel, batch: dict) -> dict:
    """future_map [B, F, Q, D_f] and waypoint_latents [B, F, D_w] of a batch, with gradients."""
    nb = count(batch)
    samples = [{k: batch[k][b] for k in SAMPLE_KEYS if k in batch} for b in range(nb)]
    lays = [model.layout(s) for s in samples]
    ctxs = [model.context_embeddings(s, lay) for s, lay in zip(samples, lays)]
    tmax = max(c.shape[0] for c in ctxs)
    hidden = model.hidden
    embeds = ctxs[0].new_zeros(nb, tmax, hidden)
    positions = torch.zeros(3, nb, tmax, dtype=torch.long)
    mask = torch.zeros(nb, tmax, dtype=torch.long)
    for b, (c, lay) in enumerate(zip(ctxs, lays)):
        t = c.shape[0]
        embeds[b, tmax - t:] = c
        positions[:, b, tmax - t:] = lay.positions
        mask[b, tmax - t:] = 1
    out = model.backbone(inputs_embeds=embeds, position_ids=positions, attention_mask=mask, use_cache=True)

    toks, poss = [], []
    for s, lay in zip(samples, lays):
        vis, vis_pos, wq, wq_pos = model.query_tokens(s, lay)
        toks.append(torch.cat([vis, wq]))
        poss.append(torch.cat([vis_pos, wq_pos], dim=1))
    f, qn = batch["query_coords"].shape[1], batch["query_coords"].shape[2]
    h = read_queries(model, out.past_key_values, torch.stack(toks), torch.stack(poss, dim=1), mask)
    return {
        "future_map": model.map_head(h[:, : f * qn]).reshape(nb, f, qn, -1),
        "waypoint_latents": model.waypoint_head(h[:, f * qn:]),
    }


def masked_mse_rows(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor):
    """Per-sample masked MSE (paper eq. 6) of `[B, L, d]` rows and whether each is defined."""
    d = pred.shape[-1]
    m = mask.reshape(mask.shape[0], -1).to(pred.dtype)
    err = ((pred - target) ** 2).reshape(pred.shape[0], -1, d).sum(-1)
    total = m.sum(1)
    return (m * err).sum(1) / (d * total.clamp(min=1)), total > 0


def masked_cosine_rows(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor):
    """Per-sample masked mean of 1 - cos(pred, target) over rows, and whether each is defined."""
    d = pred.shape[-1]
    m = mask.reshape(mask.shape[0], -1).to(pred.dtype)
    cos = torch.nn.functional.cosine_similarity(pred.reshape(pred.shape[0], -1, d),
                                                target.reshape(target.shape[0], -1, d), dim=-1)
    total = m.sum(1)
    return (m * (1.0 - cos)).sum(1) / total.clamp(min=1), total > 0


# How the map term compares a predicted feature with its target. The simulator's features are
# unit vectors that differ little between voxels, so a plain MSE is about 1e-3 of the waypoint
# term; "standardised" divides each dimension's error by the training targets' spread there
# (the scale the features differ on), "cosine" compares directions, as the explorer does.
MAP_LOSSES = ("mse", "standardised", "cosine")


def target_rows(data: dict, chunk: int = 4096):
    """The valid map targets in float64, a chunk of samples at a time: selected all at once they
    would take several times the targets' own memory."""
    for i in range(0, count(data), chunk):
        yield data["target_map"][i:i + chunk][data["target_mask"][i:i + chunk].bool()].double()


def target_moments(train: dict) -> tuple[torch.Tensor, torch.Tensor]:
    """The mean and the (unbiased) standard deviation `[D_f]` of the valid training map targets."""
    n = sum(rows.shape[0] for rows in target_rows(train))
    mean = sum(rows.sum(0) for rows in target_rows(train)) / n
    var = sum(((rows - mean) ** 2).sum(0) for rows in target_rows(train)) / (n - 1)
    return mean, var.sqrt()


def feature_spread(train: dict) -> torch.Tensor:
    """Per-dimension standard deviation `[D_f]` of the valid training map targets."""
    return target_moments(train)[1].clamp(min=1e-6).float()


def batch_losses(model: GlamModel, out: dict, batch: dict, map_loss: str = "mse",
                 spread: torch.Tensor | None = None) -> dict:
    """Per-sample map and waypoint losses `[B]` and their flags; L = lambda_v L_map + lambda_w L_wp."""
    cfg = model.cfg
    pred, target = out["future_map"], batch["target_map"].float()
    if map_loss == "mse":
        lmap, has_map = masked_mse_rows(pred, target, batch["target_mask"])
    elif map_loss == "standardised":
        lmap, has_map = masked_mse_rows(pred / spread, target / spread, batch["target_mask"])
    elif map_loss == "cosine":
        lmap, has_map = masked_cosine_rows(pred, target, batch["target_mask"])
    else:
        raise ValueError(f"map loss {map_loss!r}: expected one of {MAP_LOSSES}")
    with torch.no_grad():
        latent = model.waypoint_encoder(normalize(batch["target_waypoints"].float(), cfg.s_x, cfg.s_y))
    lwp, has_wp = masked_mse_rows(out["waypoint_latents"], latent, batch["waypoint_mask"])
    return {"map": lmap, "has_map": has_map, "waypoint": lwp, "has_waypoint": has_wp}


def objective(model: GlamModel, losses: dict) -> torch.Tensor:
    """Eq. 5 averaged over the samples that have each target."""
    cfg = model.cfg
    total = losses["map"].new_zeros(())
    for name, weight in (("map", cfg.lambda_v), ("waypoint", cfg.lambda_w)):
        has = losses[f"has_{name}"]
        if bool(has.any()):
            total = total + weight * losses[name][has].mean()
    return total


# ---- stage 1: the waypoint coder -----------------------------------------------------------
@dataclass
class CoderSettings:
    # A budget in optimiser steps, not epochs: the coder is a small MLP over 2-D points that
    # converges long before an epoch of a large data set (300 epochs of the hard-homes waypoints
    # would be 15 minutes of a 2-core CPU for a loss already at 1e-6).
    steps: int = 20_000
    lr: float = 3e-3
    batch: int = 512
    seed: int = 0
    log_every: int = 500


def pretrain_waypoint_coder(model: GlamModel, train: dict, settings: CoderSettings, log=print) -> list[dict]:
    """Fits rho(phi(u)) = u on the normalised valid training waypoints, then freezes both."""
    cfg = model.cfg
    wps = train["target_waypoints"][train["waypoint_mask"].bool()].float()
    u = normalize(wps, cfg.s_x, cfg.s_y)
    gen = torch.Generator().manual_seed(settings.seed)
    params = list(model.waypoint_encoder.parameters()) + list(model.waypoint_decoder.parameters())
    opt = torch.optim.Adam(params, lr=settings.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, settings.steps)
    history, total, seen, perm, at = [], 0.0, 0, torch.randperm(u.shape[0], generator=gen), 0
    for step in range(settings.steps):
        if at >= u.shape[0]:
            perm, at = torch.randperm(u.shape[0], generator=gen), 0
        x = u[perm[at:at + settings.batch]]
        at += settings.batch
        loss = ((model.waypoint_decoder(model.waypoint_encoder(x)) - x) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        total, seen = total + loss.item() * x.shape[0], seen + x.shape[0]
        if (step + 1) % settings.log_every == 0 or step + 1 == settings.steps:
            history.append({"step": step + 1, "epoch": (step + 1) * settings.batch / u.shape[0],
                            "reconstruction_mse": total / seen})
            total, seen = 0.0, 0
            if len(history) % 10 == 1 or step + 1 == settings.steps:
                log(f"coder step {step + 1}/{settings.steps} (epoch {history[-1]['epoch']:.1f}): "
                    f"reconstruction mse {history[-1]['reconstruction_mse']:.3e}")
    for p in params:
        p.requires_grad_(False)
    return history


# ---- stage 2: the world model --------------------------------------------------------------
@dataclass
class TrainSettings:
    # The budget is in optimiser steps, so that the schedule, the checkpoints and a resumed run
    # are the same on any machine; max_minutes only stops a run early, at a checkpoint.
    steps: int = 6000
    eval_every: int = 500
    batch: int = 16
    lr: float = 1e-3
    weight_decay: float = 0.01
    warmup_steps: int = 100
    clip: float = 1.0
    seed: int = 0
    max_minutes: float = 90.0
    map_loss: str = "mse"
    # Visual queries per horizon step read in each training step (all when None), drawn afresh
    # per batch. Queries never see one another, so dropping some changes nothing for the others;
    # the map loss is then a sample of the full masked mean, at a quarter of the reading cost.
    query_subset: int | None = 4


def query_sample(batch: dict, keep: int | None, gen: torch.Generator) -> dict:
    """The batch with `keep` of its Q visual queries (the same ones for every sample of the batch)."""
    q = batch["query_coords"].shape[2]
    if keep is None or keep >= q:
        return batch
    pick = torch.randperm(q, generator=gen)[:keep]
    return {k: v[:, :, pick] if k in ("query_coords", "target_map", "target_mask") else v for k, v in batch.items()}


def world_parameters(model: GlamModel) -> list[torch.nn.Parameter]:
    return [p for n, p in model.named_parameters() if not n.startswith(("waypoint_encoder.", "waypoint_decoder."))]


def lr_factor(step: int, total: int, warmup: int) -> float:
    """Linear warm-up to 1 over `warmup` steps, then cosine decay to 0 at `total`."""
    if step < warmup:
        return (step + 1) / warmup
    return 0.5 * (1.0 + math.cos(math.pi * min(1.0, (step - warmup) / max(1, total - warmup))))


@torch.no_grad()
def evaluate(model: GlamModel, data: dict, batch: int, map_loss: str = "mse",
             spread: torch.Tensor | None = None, mean_feature: torch.Tensor | None = None) -> dict:
    """Mean map, waypoint and total losses (the training objective's terms) over the samples that
    have each target; and, the same whatever the objective, the plain masked MSE of the map
    (`map_mse`) and, given the mean training feature, the mean cosine of the prediction's and the
    target's departures from it (`map_centred_cosine`)."""
    model.eval()
    sums = {"map": 0.0, "waypoint": 0.0, "map_mse": 0.0}
    counts = {"map": 0, "waypoint": 0, "map_mse": 0}
    cos_sum, cos_n = 0.0, 0
    for i in range(0, count(data), batch):
        b = take(data, slice(i, i + batch))
        out = batch_forward(model, b)
        losses = batch_losses(model, out, b, map_loss, spread)
        losses["map_mse"], losses["has_map_mse"] = masked_mse_rows(out["future_map"], b["target_map"].float(),
                                                                   b["target_mask"])
        for name in sums:
            has = losses[f"has_{name}"]
            sums[name] += float(losses[name][has].sum())
            counts[name] += int(has.sum())
        if mean_feature is not None:
            cos = centred_cosine(out, b, mean_feature)
            cos_sum, cos_n = cos_sum + float(cos.sum()), cos_n + cos.numel()
    means = {name: sums[name] / max(1, counts[name]) for name in sums}
    means["loss"] = model.cfg.lambda_v * means["map"] + model.cfg.lambda_w * means["waypoint"]
    if mean_feature is not None:
        means["map_centred_cosine"] = cos_sum / max(1, cos_n)
    return means


def centred_cosine(out: dict, batch: dict, mean_feature: torch.Tensor) -> torch.Tensor:
    """Per valid query, the cosine of the prediction's and the target's departures from the mean
    training feature: the part of a feature that tells one object from another."""
    m = batch["target_mask"].bool()
    return torch.nn.functional.cosine_similarity(out["future_map"][m] - mean_feature,
                                                 batch["target_map"][m].float() - mean_feature, dim=-1)


def copy_nearest(batch: dict) -> torch.Tensor:
    """`[B, F, Q, D_f]`: at every query, the feature of the valid map token nearest it (squared
    distance of coords, ties to the lower slot), any history step; zero where a sample has no
    valid token. The lookup a world model must beat to add anything."""
    coords = batch["map_coords"].float()  # [B, S, 3]
    queries = batch["query_coords"].float()  # [B, F, Q, 3]
    b, f, q, _ = queries.shape
    d2 = torch.cdist(queries.reshape(b, f * q, 3), coords) ** 2  # [B, FQ, S]
    d2 = d2.masked_fill(~batch["map_mask"].bool()[:, None, :], float("inf"))
    nearest = d2.argmin(dim=-1)  # [B, FQ]
    feats = torch.gather(batch["map_features"].float(), 1,
                         nearest[..., None].expand(-1, -1, batch["map_features"].shape[-1]))
    feats = feats * batch["map_mask"].bool().any(dim=1).float()[:, None, None]
    return feats.reshape(b, f, q, -1)


def mean_target_feature(train: dict) -> torch.Tensor:
    """The mean `[D_f]` of the valid training map targets."""
    return target_moments(train)[0].float()


@functools.lru_cache(maxsize=1)
def epoch_permutation(n: int, seed: int, epoch: int) -> torch.Tensor:
    """The seeded order of the training samples in one epoch (made once per epoch)."""
    return torch.randperm(n, generator=torch.Generator().manual_seed(seed * 1000 + epoch))


def batch_order(n: int, batch: int, seed: int, step: int) -> torch.Tensor:
    """The sample indices of optimiser step `step`: epochs of seeded permutations, cut in
    batches (the last batch of an epoch may be short), so a resumed run sees the same batches."""
    epoch, i = divmod(step, math.ceil(n / batch))
    return epoch_permutation(n, seed, epoch)[i * batch:(i + 1) * batch]


def train_world_model(model: GlamModel, train: dict, val: dict, settings: TrainSettings, out: Path,
                      log=print) -> list[dict]:
    """Trains for `settings.steps` optimiser steps, with a val loss and a checkpoint in
    `out/checkpoint.pt` every `eval_every` steps (resumed from when present) and their history in
    `out/history.json`."""
    out.mkdir(parents=True, exist_ok=True)
    params = world_parameters(model)
    opt = torch.optim.AdamW(params, lr=settings.lr, weight_decay=settings.weight_decay)
    n = count(train)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: lr_factor(s, settings.steps, settings.warmup_steps))
    spread, mean_feature = feature_spread(train), mean_target_feature(train)
    ckpt = out / "checkpoint.pt"
    history, start = [], 0
    if ckpt.exists():
        state = torch.load(ckpt, weights_only=False)
        if state["settings"] != asdict(settings):
            raise ValueError(f"{ckpt}: made with settings {state['settings']}, not {asdict(settings)}")
        if state["train_samples"] != n:
            raise ValueError(f"{ckpt}: made on {state['train_samples']} training samples, not {n}")
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        history, start = state["history"], state["step"]
        log(f"resumed from {ckpt} at step {start}")
    # The time budget counts the minutes before a resume too (the checkpoints' own times), so that
    # an interrupted run stops where an uninterrupted one would have.
    spent = sum(row["seconds"] for row in history)
    began = time.time() - spent
    if start < settings.steps and spent / 60 > settings.max_minutes:
        log(f"stopping at step {start}: the time budget of {settings.max_minutes} min was spent before the resume")
        start = settings.steps
    run = {"map": 0.0, "waypoint": 0.0, "loss": 0.0, "batches": 0}
    t0 = time.time()
    model.train()
    for step in range(start, settings.steps):
        gen = torch.Generator().manual_seed(settings.seed * 1_000_003 + step)
        idx = batch_order(n, settings.batch, settings.seed, step)
        b = query_sample(take(train, idx), settings.query_subset, gen)
        losses = batch_losses(model, batch_forward(model, b), b, settings.map_loss, spread)
        loss = objective(model, losses)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, settings.clip)
        opt.step()
        sched.step()
        run["loss"] += loss.item()
        for name in ("map", "waypoint"):
            has = losses[f"has_{name}"]
            run[name] += losses[name][has].mean().item() if bool(has.any()) else 0.0
        run["batches"] += 1
        if step % 50 == 0:
            rate = run["batches"] * settings.batch / (time.time() - t0)
            log(f"step {step}/{settings.steps} (epoch {step * settings.batch / n:.2f}): loss {loss.item():.4f} "
                f"lr {sched.get_last_lr()[0]:.2e} ({rate:.1f} samples/s)")
        done = step + 1
        if done % settings.eval_every and done != settings.steps:
            continue
        k = run.pop("batches")
        row = {"step": done, "epoch": done * settings.batch / n, "train": {name: v / k for name, v in run.items()},
               "val": evaluate(model, val, settings.batch * 4, settings.map_loss, spread, mean_feature),
               "seconds": time.time() - t0}
        model.train()
        history.append(row)
        v = row["val"]
        log(f"step {done}: train loss {row['train']['loss']:.4f}, val loss {v['loss']:.4f} "
            f"(map {v['map']:.4f}, waypoint {v['waypoint']:.4f}; map mse {v['map_mse']:.3e}, "
            f"centred cosine {v['map_centred_cosine']:.4f}), {row['seconds']:.0f} s")
        torch.save({"model": model.state_dict(), "optimizer": opt.state_dict(), "scheduler": sched.state_dict(),
                    "step": done, "history": history, "settings": asdict(settings), "train_samples": n}, ckpt)
        (out / "history.json").write_text(json.dumps(history, indent=2) + "\n")
        run = {"map": 0.0, "waypoint": 0.0, "loss": 0.0, "batches": 0}
        t0 = time.time()
        if (time.time() - began) / 60 > settings.max_minutes and done < settings.steps:
            log(f"stopping at step {done}: the time budget of {settings.max_minutes} min is spent")
            break
    model.eval()
    return history


def plot_curves(coder: list[dict], history: list[dict], path: Path) -> None:
    """PNG of the coder's reconstruction loss and the world model's train and val losses."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    axes[0].semilogy([r["step"] for r in coder], [r["reconstruction_mse"] for r in coder])
    axes[0].set(title="waypoint coder", xlabel="optimiser step", ylabel="reconstruction MSE")
    steps = [r["step"] for r in history]
    for ax, name in zip(axes[1:], ("map", "waypoint")):
        ax.plot(steps, [r["train"][name] for r in history], "o-", label="train")
        ax.plot(steps, [r["val"][name] for r in history], "s-", label="val")
        ax.set(title=f"{name} loss", xlabel="optimiser step", ylabel="training objective")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
