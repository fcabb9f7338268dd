#!/usr/bin/env python3
"""Build the tiny GLaM model directories and cases under tests/fixtures/.

Run from the repository root (with scripts/requirements.txt installed):
  PYTHONPATH=python python3 scripts/make_glam_fixtures.py [--untrained-tiny]

Writes
  tests/fixtures/glam-qwen3_5/, tests/fixtures/glam-qwen3/       model directories (f32, random)
  tests/fixtures/glam_cases/<model>.batch.{in,ref}.safetensors   B = 3 samples and the reference
  tests/fixtures/glam_cases/select_tokens.safetensors            the token sort on ties
  tests/fixtures/glam_cases/tokenizer.safetensors                goal phrases and their ids
  models/glam-tiny/, only with --untrained-tiny                  random weights (bf16 backbone): the
                                                                 starting point of scripts/train_glam.sh

The reference outputs are computed by `glam_ref` from the directory as written (reloaded), so they
are exactly what the stored weights give. The self-checks of glam_ref.selfcheck run on every case.
"""
import copy
import json
import math
import shutil
import struct
import sys
from pathlib import Path

import torch
from safetensors.torch import save_file

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "python"))
sys.path.insert(0, str(ROOT / "scripts"))

import transformers  # noqa: E402
from transformers import Qwen3Config, Qwen3_5TextConfig  # noqa: E402

from glam_ref.config import GlamConfig  # noqa: E402
from glam_ref.export import load_model_dir, save_model_dir  # noqa: E402
from glam_ref.model import SAMPLE_KEYS, GlamModel, predict_batch  # noqa: E402
from glam_ref.selfcheck import run_all  # noqa: E402
from glam_ref.tokenizer import build_tokenizer, encode  # noqa: E402
from glam_ref.tokens import select_tokens  # noqa: E402
from make_fixtures import draw_param  # noqa: E402

FIX = ROOT / "tests" / "fixtures"
CASES = FIX / "glam_cases"
TINY = ROOT / "models" / "glam-tiny"
VOCAB = 160


def randomize(model: GlamModel, gen: torch.Generator) -> None:
    """Every parameter drawn at random (as scripts/make_fixtures.py does), GLaM heads included."""
    qwen3_5 = model.kind != "qwen3"
    with torch.no_grad():
        for name, p in model.named_parameters():
            if name.startswith("backbone."):
                draw_param(name, p, gen, qwen3_5)
            elif name in ("hist_embed", "query_v", "query_w"):
                p.copy_(torch.randn(p.shape, generator=gen))
            elif name == "waypoint_encoder.3.weight":  # LayerNorm scale
                p.copy_(1.0 + 0.2 * torch.randn(p.shape, generator=gen))
            elif p.ndim >= 2:
                p.copy_(torch.randn(p.shape, generator=gen) / math.sqrt(p.shape[1]))
            else:
                p.copy_(0.1 * torch.randn(p.shape, generator=gen))


def qwen3_5_config(**kw) -> Qwen3_5TextConfig:
    base = dict(
        vocab_size=VOCAB, hidden_size=64, intermediate_size=80, num_hidden_layers=4,
        layer_types=["linear_attention", "linear_attention", "linear_attention", "full_attention"],
        num_attention_heads=4, num_key_value_heads=2, head_dim=32, rms_norm_eps=1e-6,
        linear_conv_kernel_dim=4, linear_key_head_dim=16, linear_value_head_dim=24,
        linear_num_key_heads=2, linear_num_value_heads=4, max_position_embeddings=1024,
        rope_parameters={"rope_type": "default", "rope_theta": 10000.0, "partial_rotary_factor": 0.25,
                         "mrope_section": [2, 1, 1], "mrope_interleaved": True},
        tie_word_embeddings=True,
    )
    base.update(kw)
    return Qwen3_5TextConfig(**base)


def qwen3_config() -> Qwen3Config:
    return Qwen3Config(
        vocab_size=VOCAB, hidden_size=64, intermediate_size=80, num_hidden_layers=3,
        num_attention_heads=4, num_key_value_heads=2, head_dim=16, rms_norm_eps=1e-6,
        rope_parameters={"rope_type": "default", "rope_theta": 10000.0},
        tie_word_embeddings=True, max_position_embeddings=1024,
    )


FIXTURE_GLAM = dict(d_f=12, n=30, h=3, f=2, q=5, d_w=16, d_a=8, s_x=2.0, s_y=1.5, lambda_v=1.0,
                    lambda_w=0.5, token_size=0.1, max_abs_coord=64, token_order_version=1)


# ---- inputs ----------------------------------------------------------------------------------

def inject_ties(coords: torch.Tensor, n: int, h: int) -> None:
    """Per history step, slots with equal squared distance and exact duplicates (in place)."""
    for step in range(h):
        c = coords[step * n:(step + 1) * n]
        x, y, z = c[0].tolist()
        c[1] = torch.tensor([y, x, z])        # same distance, other lexicographic order
        c[2] = torch.tensor([-x, y, z])
        c[3] = c[0]                           # exact duplicate: tie broken by slot index
        c[5] = c[4]
        c[6] = torch.tensor([3, 4, 0])        # distance 25 four ways
        c[7] = torch.tensor([0, 0, 5])
        c[8] = torch.tensor([-5, 0, 0])
        c[9] = torch.tensor([4, -3, 0])
        c[10] = torch.tensor([0, 0, 0])       # the robot's own voxel
        c[n - 1] = torch.tensor([0, 0, 0])    # ... twice, the later slot last
        c[n - 2] = c[6]


def make_batch(gen, cfg: GlamConfig, tok, phrases, masks, coord_range: int, pad_fracs, empty_step,
               target_masks, waypoint_masks) -> dict:
    """An IN dict of B = len(phrases) samples (see docs/glam-model.md for the meaning of each)."""
    nb = len(phrases)
    hn = cfg.h * cfg.n
    g = len(masks[0])
    feats = torch.randn(nb, hn, cfg.d_f, generator=gen)
    coords = torch.randint(-coord_range, coord_range + 1, (nb, hn, 3), generator=gen, dtype=torch.int32)
    mmask = torch.ones(nb, hn, dtype=torch.uint8)
    for b in range(nb):
        inject_ties(coords[b], cfg.n, cfg.h)
        if pad_fracs[b] > 0:
            mmask[b] = (torch.rand(hn, generator=gen) >= pad_fracs[b]).to(torch.uint8)
            mmask[b, 0] = 1  # keep a tie group partly valid
            mmask[b, 3] = 0  # ... and its duplicate padded
        if empty_step[b] is not None:
            s = empty_step[b]
            mmask[b, s * cfg.n:(s + 1) * cfg.n] = 0

    goal_ids = torch.zeros(nb, g, dtype=torch.int64)
    goal_mask = torch.tensor(masks, dtype=torch.uint8)
    for b, text in enumerate(phrases):
        ids = encode(tok, text)
        valid = [i for i in range(g) if masks[b][i]]
        assert len(ids) == len(valid), (text, ids, masks[b])
        # Padded goal slots hold arbitrary (in-vocabulary) ids, which must be dropped.
        goal_ids[b] = torch.randint(2, 60, (g,), generator=gen)
        goal_ids[b, valid] = torch.tensor(ids)

    xy = (torch.rand(nb, 2, generator=gen) - 0.5) * 10.0
    yaw = (torch.rand(nb, generator=gen) * 2 - 1) * math.pi
    pose = torch.cat([xy, torch.sin(yaw)[:, None], torch.cos(yaw)[:, None]], dim=1).float()

    qc = torch.randint(-coord_range, coord_range + 1, (nb, cfg.f, cfg.q, 3), generator=gen, dtype=torch.int32)
    qc[:, 0, 1] = qc[:, 0, 0]          # the same coord asked twice in one step
    qc[:, 1, 0] = qc[:, 0, 0]          # ... and in the next step
    qc[:, 0, 2] = coords[:, cfg.n + 4]  # at a map token's voxel
    qc[0, -1, -1] = torch.tensor([-coord_range, -coord_range, -coord_range])  # negative positions

    target_map = torch.randn(nb, cfg.f, cfg.q, cfg.d_f, generator=gen)
    tmask = torch.zeros(nb, cfg.f, cfg.q, dtype=torch.uint8)
    for b, kind in enumerate(target_masks):
        if kind == "random":
            tmask[b] = (torch.rand(cfg.f, cfg.q, generator=gen) < 0.7).to(torch.uint8)
            tmask[b, 0, 0], tmask[b, -1, -1] = 1, 0
        elif kind == "all":
            tmask[b] = 1
    dx = (torch.rand(nb, cfg.f, generator=gen) * 2 - 1) * cfg.s_x * 1.8  # beyond s_x: the clip matters
    dy = (torch.rand(nb, cfg.f, generator=gen) * 2 - 1) * cfg.s_y * 1.8
    dx[0, 0] = cfg.s_x * 1.6
    dy[-1, 0] = -cfg.s_y * 1.4
    dth = (torch.rand(nb, cfg.f, generator=gen) * 2 - 1) * math.pi
    target_wp = torch.stack([dx, dy, dth], dim=-1).float()
    wmask = torch.tensor(waypoint_masks, dtype=torch.uint8)

    batch = {
        "map_features": feats.float().contiguous(),
        "map_coords": coords.contiguous(),
        "map_mask": mmask.contiguous(),
        "goal_ids": goal_ids.contiguous(),
        "goal_mask": goal_mask.contiguous(),
        "pose": pose.contiguous(),
        "query_coords": qc.contiguous(),
        "target_map": target_map.float().contiguous(),
        "target_mask": tmask.contiguous(),
        "target_waypoints": target_wp.contiguous(),
        "waypoint_mask": wmask.contiguous(),
    }
    if cfg.levels is not None:
        # Version 2: every level and both kinds; padded slots hold cells out of range, which must
        # be ignored.
        level = torch.randint(0, cfg.levels + 1, (nb, hn), generator=gen, dtype=torch.uint8)
        kind = torch.randint(0, 2, (nb, hn), generator=gen, dtype=torch.uint8)
        cells = torch.stack([level, kind], dim=-1)
        cells[mmask == 0] = 200
        batch["map_cells"] = cells.contiguous()
    return batch


def fixture_batch(gen, cfg, tok) -> dict:
    return make_batch(
        gen, cfg, tok,
        phrases=["Navigate to the toilet.", "find a chair", "where is the potted plant"],
        masks=[[1, 1, 1, 1, 1], [1, 1, 0, 1, 0], [1, 1, 1, 1, 1]],
        coord_range=20, pad_fracs=[0.0, 0.3, 0.4], empty_step=[None, None, 1],
        target_masks=["random", "random", "none"],
        waypoint_masks=[[1, 1], [0, 0], [1, 0]],
    )


# ---- models ----------------------------------------------------------------------------------

def build(backbone_cfg, glam_cfg: GlamConfig, out: Path, gen, tok, backbone_dtype=None):
    model = GlamModel(backbone_cfg, glam_cfg).float()
    randomize(model, gen)
    save_model_dir(model, out, tok, backbone_dtype=backbone_dtype)
    return load_model_dir(out)  # exactly the stored values


def write_case(name: str, model: GlamModel, batch: dict) -> None:
    for b in range(batch["map_features"].shape[0]):
        sample = {k: batch[k][b] for k in batch}
        model.validate(sample)
    ref = predict_batch(model, batch)
    CASES.mkdir(parents=True, exist_ok=True)
    save_file(batch, CASES / f"{name}.batch.in.safetensors")
    save_file({k: v.contiguous() for k, v in ref.items()}, CASES / f"{name}.batch.ref.safetensors")
    record = {"reference": f"glam_ref on transformers {transformers.__version__} (torch {torch.__version__}) "
                           "in bf16 against itself in f32, same weights and batch",
              "rel_err": bf16_errors(model, batch, ref)}
    (CASES / f"{name}.batch.bf16.json").write_text(json.dumps(record, indent=1) + "\n")
    run_all(model, batch, label=name)
    print(f"{name}: loss {ref['loss'].tolist()}, has_map {ref['has_map_target'].tolist()}, "
          f"has_wp {ref['has_waypoint_target'].tolist()}")


def bf16_errors(model: GlamModel, batch: dict, ref: dict) -> dict:
    """The reference's own bf16 forward against its f32 one: per prediction, ||bf16 - f32|| /
    ||f32||. The engine's bf16 path is held to this."""
    half = copy.deepcopy(model).to(torch.bfloat16)
    cast = {k: v.to(torch.bfloat16) if v.is_floating_point() else v for k, v in batch.items()
            if k in SAMPLE_KEYS}
    with torch.no_grad():
        got = predict_batch(half, cast)
    errors = {}
    for k in ["future_map", "waypoint_latents", "waypoints"]:
        r, g = ref[k].double(), got[k].double()
        errors[k] = ((g - r).norm() / r.norm()).item()
    return errors


def fixture_models(gen, tok) -> None:
    cfg = GlamConfig(**FIXTURE_GLAM, mrope_section=None)
    model = build(qwen3_5_config(), cfg, FIX / "glam-qwen3_5", gen, tok)
    write_case("glam-qwen3_5", model, fixture_batch(gen, cfg, tok))

    cfg = GlamConfig(**FIXTURE_GLAM, mrope_section=[3, 3, 2])
    model = build(qwen3_config(), cfg, FIX / "glam-qwen3", gen, tok)
    write_case("glam-qwen3", model, fixture_batch(gen, cfg, tok))


V2 = FIX / "glam-qwen3_5-v2"


def fixture_model_v2(tok) -> None:
    """Version 2's map tokens (docs/glam-model.md, "Map tokens, version 2"): cells of levels
    0..4 of both kinds, at coordinates across a 50 m home. Its own generator, so that the
    version-1 fixtures stay as they were."""
    gen = torch.Generator().manual_seed(20261222)
    cfg = GlamConfig(**{**FIXTURE_GLAM, "max_abs_coord": 512, "token_order_version": 2, "levels": 4},
                     mrope_section=None)
    model = build(qwen3_5_config(), cfg, V2, gen, tok)
    batch = make_batch(
        gen, cfg, tok,
        phrases=["find a chair", "Navigate to the toilet."],
        masks=[[1, 1, 1, 0, 0], [1, 1, 1, 1, 1]],
        coord_range=500, pad_fracs=[0.0, 0.3], empty_step=[None, 2],
        target_masks=["random", "all"],
        waypoint_masks=[[1, 1], [1, 0]],
    )
    write_case("glam-qwen3_5-v2", model, batch)


def shipped_tiny(gen, tok) -> None:
    bcfg = qwen3_5_config(
        hidden_size=128, intermediate_size=256, num_attention_heads=4, num_key_value_heads=2, head_dim=64,
        linear_key_head_dim=32, linear_value_head_dim=32, linear_num_key_heads=2, linear_num_value_heads=4,
        vocab_size=512,
        rope_parameters={"rope_type": "default", "rope_theta": 1e7, "partial_rotary_factor": 0.25,
                         "mrope_section": [3, 3, 2], "mrope_interleaved": True},
    )
    cfg = GlamConfig(d_f=32, n=64, h=4, f=4, q=16, d_w=32, d_a=16, s_x=2.0, s_y=2.0, lambda_v=1.0,
                     lambda_w=1.0, token_size=0.1, max_abs_coord=128, mrope_section=[3, 3, 2],
                     token_order_version=1)
    model = build(bcfg, cfg, TINY, gen, tok, backbone_dtype=torch.bfloat16)
    batch = make_batch(
        gen, cfg, tok,
        phrases=["Go to the bed in the bedroom.", "find the sofa near the tv"],
        masks=[[1, 1, 1, 1, 1, 1, 1, 1], [1, 1, 1, 1, 1, 1, 0, 0]],
        coord_range=40, pad_fracs=[0.0, 0.25], empty_step=[None, None],
        target_masks=["random", "random"], waypoint_masks=[[1, 1, 1, 1], [1, 1, 0, 1]],
    )
    save_file(batch, TINY / "example.in.safetensors")
    for b in range(2):
        model.validate({k: batch[k][b] for k in batch})
    run_all(model, batch, label="glam-tiny")


def select_tokens_case(gen) -> None:
    coords = torch.randint(-3, 4, (40, 3), generator=gen, dtype=torch.int32)  # small range: many ties
    coords[5] = coords[2]
    coords[17] = coords[2]
    coords[30] = torch.tensor([0, 0, 0])
    coords[31] = torch.tensor([0, 0, 0])
    coords[20] = torch.tensor([1, 2, 2])
    coords[21] = torch.tensor([2, 2, 1])
    coords[22] = torch.tensor([-2, 1, 2])
    coords[23] = torch.tensor([3, 0, 0])
    valid = (torch.rand(40, generator=gen) < 0.75).to(torch.uint8)
    valid[[2, 5, 17, 20, 21, 22, 23, 30]] = 1
    valid[31] = 0
    order = select_tokens(coords, valid)
    order_limit = select_tokens(coords, valid, limit=10)
    CASES.mkdir(parents=True, exist_ok=True)
    save_file({"coords": coords.contiguous(), "valid": valid, "order": order, "order_limit": order_limit},
              CASES / "select_tokens.safetensors")


TOKENIZER_PHRASES = [
    "find a chair",
    "Go to the bed.",
    "Navigate to the TOILET!",
    "where is the potted plant?",
    "look for the tv_monitor near the sofa",
    "find the couch in the living room",
    "go to the zebra, next to the kitchen",
]


def tokenizer_case(tok) -> None:
    tensors, meta = {}, {}
    for i, text in enumerate(TOKENIZER_PHRASES):
        tensors[f"ids.{i}"] = torch.tensor(encode(tok, text), dtype=torch.int64)
        meta[f"phrase.{i}"] = text
    CASES.mkdir(parents=True, exist_ok=True)
    save_sorted(tensors, CASES / "tokenizer.safetensors", metadata=meta)


def save_sorted(tensors: dict, path: Path, metadata: dict) -> None:
    """A safetensors file with its header keys sorted, so that the bytes are reproducible
    (`save_file` writes several metadata entries in a random order)."""
    header, blobs, offset = {"__metadata__": dict(sorted(metadata.items()))}, [], 0
    dtypes = {torch.int64: "I64", torch.float32: "F32", torch.int32: "I32", torch.uint8: "U8"}
    for name in sorted(tensors):
        t = tensors[name].contiguous()
        data = t.numpy().tobytes()
        header[name] = {"dtype": dtypes[t.dtype], "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    raw = json.dumps(header, separators=(",", ":")).encode()
    raw += b" " * (-len(raw) % 8)
    with open(path, "wb") as fh:
        fh.write(struct.pack("<Q", len(raw)) + raw + b"".join(blobs))


def main():
    torch.set_num_threads(2)
    torch.manual_seed(0)
    gen = torch.Generator().manual_seed(20261215)
    tok = build_tokenizer()
    shutil.rmtree(CASES, ignore_errors=True)
    fixture_models(gen, tok)
    select_tokens_case(gen)
    tokenizer_case(tok)
    fixture_model_v2(tok)
    # models/glam-tiny is the trained model of scripts/train_glam.sh; this writes its random
    # starting point (the architecture and tokenizer the training takes) only when asked.
    if "--untrained-tiny" in sys.argv:
        shipped_tiny(gen, tok)

    files = [p for d in (FIX / "glam-qwen3_5", FIX / "glam-qwen3", V2, CASES) for p in sorted(d.rglob("*"))
             if p.is_file()]
    total = sum(p.stat().st_size for p in files)
    for p in files:
        print(f"{p.stat().st_size:>9}  {p.relative_to(ROOT)}")
    print(f"total: {total / 1e6:.3f} MB in {len(files)} files")


if __name__ == "__main__":
    main()
