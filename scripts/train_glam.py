#!/usr/bin/env python3
"""Train GLaM on sliced simulator episodes and export a model directory (run by scripts/train_glam.sh).

    python scripts/train_glam.py --base DIR --samples DIR --work DIR --out DIR [--steps 6000] [--max-minutes 90]
        [--map-loss mse|standardised|cosine] [--hidden 128 --layers 4]

--base holds the architecture (config.json, which --hidden and --layers resize, glam.json with s_x, s_y written by `glam slice
--write-scales`, tokenizer.json); --samples is a `glam slice` folder with train and val splits.
Writes into --work: coder.json, checkpoint.pt, history.json, training.log, curves.png,
predictor_eval.json (held-out losses against two trivial predictors), and into --out the model
directory with example.in.safetensors (val samples) and example.ref.safetensors (this model's
PyTorch outputs on them, for the engine's parity test).
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from dataclasses import asdict
from pathlib import Path

import torch
from safetensors.torch import save_file
from transformers import AutoConfig

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "python"))
from glam_ref.config import GlamConfig  # noqa: E402
from glam_ref.export import load_model_dir, save_model_dir  # noqa: E402
from glam_ref.model import GlamModel, predict_batch  # noqa: E402
from glam_ref.train import (MAP_LOSSES, CoderSettings, TrainSettings, batch_forward, batch_losses,  # noqa: E402
                            centred_cosine, copy_nearest, count, load_split, mean_target_feature, plot_curves, pretrain_waypoint_coder, take, train_world_model)
from glam_ref.waypoint import normalize  # noqa: E402


def init_heads(model: GlamModel, seed: int, mean_feature: torch.Tensor) -> None:
    """The learned vectors start as small random draws (zeros would make every query alike);
    the map head starts at the mean training feature, which the features differ little from."""
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in (model.hist_embed, model.query_v, model.query_w):
            p.copy_(0.02 * torch.randn(p.shape, generator=gen))
        model.map_head.bias.copy_(mean_feature)


def resized(config, hidden: int | None, layers: int | None):
    """The backbone config at another width or depth: the MLP twice the width, and the layer
    pattern of the base (its last layer type, full attention, every fourth layer) over the depth."""
    if hidden is not None:
        config.hidden_size = hidden
        config.intermediate_size = 2 * hidden
    if layers is not None:
        config.num_hidden_layers = layers
        if getattr(config, "layer_types", None) is not None:
            config.layer_types = ["full_attention" if (i + 1) % 4 == 0 else "linear_attention"
                                  for i in range(layers)]
    return config


def interval(lo: float, hi: float) -> list[float]:
    return [lo, hi]


def mean_ci(x: torch.Tensor) -> dict:
    """Mean with a normal 95% interval over samples."""
    x = x.double()
    n = x.numel()
    m = float(x.mean())
    se = float(x.std(unbiased=True)) / math.sqrt(n) if n > 1 else float("nan")
    return {"mean": m, "ci95": interval(m - 1.96 * se, m + 1.96 * se), "n": n}


@torch.no_grad()
def predictor_eval(model: GlamModel, train: dict, val: dict, batch: int) -> dict:
    """Held-out losses of the model and of two trivial predictors, per sample, with intervals:
    the mean training target feature everywhere for the map, and one constant forward waypoint
    (the mean training dx, no sideways motion, no turn) for every horizon step; and, for the map,
    the feature of the observed token nearest each query (copy-nearest)."""
    cfg = model.cfg
    mean_feature = mean_target_feature(train)
    wmask = train["waypoint_mask"].bool()
    forward = float(train["target_waypoints"][wmask][:, 0].double().mean())
    const_wp = torch.tensor([forward, 0.0, 0.0])
    const_latent = model.waypoint_encoder(normalize(const_wp, cfg.s_x, cfg.s_y))
    rows = {"glam": {"map": [], "waypoint": []}, "baseline": {"map": [], "waypoint": []},
            "copy_nearest": {"map": [], "waypoint": []}}
    has = {"map": [], "waypoint": []}
    centred = []
    for i in range(0, count(val), batch):
        b = take(val, slice(i, i + batch))
        out = batch_forward(model, b)
        trivial = {"future_map": mean_feature.expand_as(out["future_map"]),
                   "waypoint_latents": const_latent.expand_as(out["waypoint_latents"])}
        copied = {"future_map": copy_nearest(b), "waypoint_latents": trivial["waypoint_latents"]}
        for name, o in (("glam", out), ("baseline", trivial), ("copy_nearest", copied)):
            losses = batch_losses(model, o, b)
            for term in ("map", "waypoint"):
                rows[name][term].append(losses[term])
        for term in ("map", "waypoint"):
            has[term].append(losses[f"has_{term}"])
        # The trivial predictor departs from the mean feature nowhere, so it has no such cosine.
        centred.append(centred_cosine(out, b, mean_feature))
    report = {"samples": count(val), "mean_training_feature_norm": float(mean_feature.norm()),
              "constant_waypoint": const_wp.tolist()}
    report["map_centred_cosine"] = mean_ci(torch.cat(centred))
    for term, label in (("map", "map loss (mean training feature)"),
                        ("waypoint", "waypoint loss (constant forward waypoint)")):
        keep = torch.cat(has[term])
        g, t = torch.cat(rows["glam"][term])[keep], torch.cat(rows["baseline"][term])[keep]
        report[term] = {"baseline": label, "glam": mean_ci(g), "trivial": mean_ci(t),
                        "glam_minus_trivial": mean_ci(g - t)}
        if term == "map":
            c = torch.cat(rows["copy_nearest"][term])[keep]
            report[term]["copy_nearest"] = mean_ci(c)
            report[term]["glam_minus_copy_nearest"] = mean_ci(g - c)
    return report


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, type=Path)
    ap.add_argument("--samples", required=True, type=Path)
    ap.add_argument("--extra-samples", type=Path,
                    help="a second `glam slice` folder (learner states relabelled by the expert) "
                         "whose train split is added to the expert's; val stays the expert's")
    ap.add_argument("--work", required=True, type=Path)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--steps", type=int, default=TrainSettings.steps, help="optimiser steps")
    ap.add_argument("--eval-every", type=int, default=TrainSettings.eval_every)
    ap.add_argument("--val-samples", type=int, default=2000,
                    help="val samples (evenly spaced) of the loss at each checkpoint; the final report takes all")
    ap.add_argument("--map-loss", choices=MAP_LOSSES, default=TrainSettings.map_loss)
    ap.add_argument("--hidden", type=int, help="backbone width (default: the base config's)")
    ap.add_argument("--layers", type=int, help="backbone depth (default: the base config's)")
    ap.add_argument("--batch", type=int, default=TrainSettings.batch)
    ap.add_argument("--lr", type=float, default=TrainSettings.lr)
    ap.add_argument("--query-subset", type=int, default=TrainSettings.query_subset)
    ap.add_argument("--max-minutes", type=float, default=TrainSettings.max_minutes)
    ap.add_argument("--lambda-v", type=float, help="weight of the map loss (default: glam.json's)")
    ap.add_argument("--lambda-w", type=float, help="weight of the waypoint loss (default: glam.json's)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    args.work.mkdir(parents=True, exist_ok=True)
    log_file = open(args.work / "training.log", "a")

    def log(msg: str) -> None:
        print(msg, flush=True)
        log_file.write(msg + "\n")
        log_file.flush()

    manifest = json.loads((args.samples / "manifest.json").read_text())
    log("| split | scenes | episodes | steps | samples |")
    log("|---|---|---|---|---|")
    for split, s in manifest["splits"].items():
        log(f"| {split} | {s['scenes']} | {s['episodes']} | {s['steps']} | {s['samples']} |")
    train_dirs = [args.samples]
    if args.extra_samples is not None:
        extra = json.loads((args.extra_samples / "manifest.json").read_text())
        for split, s in extra["splits"].items():
            log(f"| {split} ({extra['waypoints']}) | {s['scenes']} | {s['episodes']} | {s['steps']} | {s['samples']} |")
        train_dirs.append(args.extra_samples)
    train, val = load_split(train_dirs, "train"), load_split(args.samples, "val")
    cfg = GlamConfig.load(args.base / "glam.json")
    # The weights trained with are the ones the exported glam.json gives `glam score`.
    cfg.lambda_v = cfg.lambda_v if args.lambda_v is None else args.lambda_v
    cfg.lambda_w = cfg.lambda_w if args.lambda_w is None else args.lambda_w
    log(f"s_x {cfg.s_x:.4f}, s_y {cfg.s_y:.4f} (from the training split), "
        f"lambda_v {cfg.lambda_v}, lambda_w {cfg.lambda_w}")
    backbone = resized(AutoConfig.from_pretrained(args.base), args.hidden, args.layers)
    model = GlamModel(backbone, cfg).float()
    mean_feature = mean_target_feature(train)
    init_heads(model, args.seed, mean_feature)
    log(f"backbone: hidden {backbone.hidden_size}, {backbone.num_hidden_layers} layers, "
        f"{sum(p.numel() for p in model.parameters()) / 1e6:.2f} M parameters")

    coder_path = args.work / "coder.pt"
    if coder_path.exists():
        state = torch.load(coder_path, weights_only=False)
        model.waypoint_encoder.load_state_dict(state["encoder"])
        model.waypoint_decoder.load_state_dict(state["decoder"])
        coder = state["history"]
        for p in list(model.waypoint_encoder.parameters()) + list(model.waypoint_decoder.parameters()):
            p.requires_grad_(False)
        log(f"waypoint coder loaded from {coder_path}")
    else:
        coder = pretrain_waypoint_coder(model, train, CoderSettings(seed=args.seed), log)
        torch.save({"encoder": model.waypoint_encoder.state_dict(), "decoder": model.waypoint_decoder.state_dict(),
                    "history": coder}, coder_path)
    settings = TrainSettings(steps=args.steps, eval_every=args.eval_every, batch=args.batch, lr=args.lr,
                             query_subset=args.query_subset, max_minutes=args.max_minutes, seed=args.seed,
                             map_loss=args.map_loss)
    log(f"settings: {json.dumps(asdict(settings))}")
    every = take(val, torch.linspace(0, count(val) - 1, min(args.val_samples, count(val))).long())
    history = train_world_model(model, train, every, settings, args.work, log)
    plot_curves(coder, history, args.work / "curves.png")

    save_model_dir(model, args.out)
    shutil.copy(args.base / "tokenizer.json", args.out / "tokenizer.json")
    exported = load_model_dir(args.out)
    example = take(val, torch.linspace(0, count(val) - 1, 4).long())
    example = {k: v.contiguous() for k, v in example.items()}
    save_file(example, args.out / "example.in.safetensors")
    ref = predict_batch(exported, example)
    save_file({k: v.contiguous() for k, v in ref.items()}, args.out / "example.ref.safetensors")

    report = predictor_eval(exported, train, val, settings.batch * 4)
    report["manifest"] = {split: {k: s[k] for k in ("scenes", "episodes", "steps", "samples", "per_interval")}
                          for split, s in manifest["splits"].items()}
    if args.extra_samples is not None:
        report["extra_manifest"] = {split: {k: s[k] for k in ("scenes", "episodes", "steps", "samples", "per_interval")}
                                    for split, s in extra["splits"].items()}
    report["queries_at"] = manifest.get("queries_at", "nearest")
    report["settings"] = asdict(settings)
    report["history"] = history
    (args.work / "predictor_eval.json").write_text(json.dumps(report, indent=2) + "\n")
    for term in ("map", "waypoint"):
        r = report[term]
        log(f"val {term} loss: glam {r['glam']['mean']:.4f} {r['glam']['ci95']}, "
            f"{r['baseline']} {r['trivial']['mean']:.4f} {r['trivial']['ci95']}")
    r = report["map"]["copy_nearest"]
    log(f"val map loss, copy-nearest (the nearest observed token's feature): {r['mean']:.4f} {r['ci95']}")
    c = report["map_centred_cosine"]
    log(f"val map, cosine of the prediction's and the target's departures from the mean feature: "
        f"{c['mean']:.4f} {c['ci95']}")
    log(f"model written to {args.out}")


if __name__ == "__main__":
    main()
