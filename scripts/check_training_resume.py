#!/usr/bin/env python3
"""A training run stopped at a checkpoint and resumed from its checkpoint ends with exactly the
weights of the same run uninterrupted (python/glam_ref/train.py). Needs scripts/requirements.txt
and a `glam slice` folder with train and val splits:

    python scripts/check_training_resume.py runs/train/samples runs/train/base
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import torch
from transformers import AutoConfig

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "python"))
from glam_ref.config import GlamConfig  # noqa: E402
from glam_ref.model import GlamModel  # noqa: E402
from glam_ref.train import TrainSettings, load_split, take, train_world_model  # noqa: E402


def fresh(base: Path) -> GlamModel:
    torch.manual_seed(0)
    return GlamModel(AutoConfig.from_pretrained(base), GlamConfig.load(base / "glam.json")).float()


def main() -> None:
    samples, base = Path(sys.argv[1]), Path(sys.argv[2])
    torch.set_num_threads(2)
    train = take(load_split(samples, "train"), slice(0, 48))
    val = take(load_split(samples, "val"), slice(0, 16))
    settings = TrainSettings(steps=6, eval_every=3, batch=16, warmup_steps=2, map_loss="standardised")
    quiet = lambda msg: None  # noqa: E731
    with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
        whole = fresh(base)
        train_world_model(whole, train, val, settings, Path(a), quiet)
        # The same run stopped at its first checkpoint (step 3: the time budget is spent), then resumed.
        part = fresh(base)
        stop = TrainSettings(**{**settings.__dict__, "max_minutes": 0.0})
        train_world_model(part, train, val, stop, Path(b), quiet)
        resumed = fresh(base)
        ckpt = torch.load(Path(b) / "checkpoint.pt", weights_only=False)
        ckpt["settings"] = settings.__dict__  # the budget is the only difference
        torch.save(ckpt, Path(b) / "checkpoint.pt")
        train_world_model(resumed, train, val, settings, Path(b), quiet)
        worst = max(float((p - q).abs().max()) for p, q in zip(whole.state_dict().values(),
                                                              resumed.state_dict().values()))
        print(f"largest weight difference, uninterrupted against resumed: {worst:.3e}")
        assert worst == 0.0, worst
    print("resume: exact")


if __name__ == "__main__":
    main()
