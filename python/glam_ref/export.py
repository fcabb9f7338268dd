"""Write and read a GLaM model directory (docs/glam-model.md, "Model directory").

config.json        the backbone's Hugging Face config
model.safetensors  backbone weights named as `save_pretrained` of the CausalLM writes them
                   (`model.embed_tokens.weight`, `model.layers.0....`, `model.norm.weight`; no lm_head)
glam.json          GlamConfig
glam.safetensors   `glam.*` tensors, f32
tokenizer.json     Hugging Face tokenizer of the goal text
"""
from __future__ import annotations

import shutil
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file
from transformers import AutoConfig

from .config import GlamConfig
from .model import GlamModel

ARCHITECTURES = {"qwen3": "Qwen3ForCausalLM", "qwen3_5_text": "Qwen3_5ForCausalLM",
                 "qwen3_5": "Qwen3_5ForConditionalGeneration"}


def keep_f32(name: str) -> bool:
    """Tensors published Qwen3.5 checkpoints keep in f32 inside a bf16 file."""
    return name.endswith("A_log") or "linear_attn.norm" in name


def backbone_state_dict(model: GlamModel, dtype: torch.dtype | None = None) -> dict:
    """Backbone weights under their Hugging Face names; `dtype` (e.g. bf16) casts all but keep_f32 ones."""
    prefix = "model.language_model." if model.kind == "qwen3_5" else "model."
    state = {}
    for k, v in model.backbone.state_dict().items():
        name = prefix + k
        v = v.detach()
        if dtype is not None and not keep_f32(name):
            v = v.to(dtype)
        state[name] = v.contiguous()
    return state


def save_model_dir(model: GlamModel, out: str | Path, tokenizer=None, backbone_dtype: torch.dtype | None = None,
                   clean: bool = True) -> dict:
    """Write the five files; returns the backbone state dict as stored (for reloading exactly)."""
    out = Path(out)
    if clean:
        shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    cfg = model.backbone_config
    if not getattr(cfg, "architectures", None):
        cfg.architectures = [ARCHITECTURES[model.kind]]
    cfg.save_pretrained(out)
    state = backbone_state_dict(model, backbone_dtype)
    save_file(state, out / "model.safetensors", metadata={"format": "pt"})
    model.cfg.save(out / "glam.json")
    save_file(model.glam_state_dict(), out / "glam.safetensors", metadata={"format": "pt"})
    if tokenizer is not None:
        tokenizer.save(str(out / "tokenizer.json"))
    return state


def load_backbone_tensors(path: Path) -> dict:
    index = path / "model.safetensors.index.json"
    if index.exists():
        import json
        files = sorted(set(json.loads(index.read_text())["weight_map"].values()))
        tensors = {}
        for f in files:
            tensors.update(load_file(path / f))
        return tensors
    return load_file(path / "model.safetensors")


def load_model_dir(path: str | Path) -> GlamModel:
    """GlamModel in f32 from a model directory (bf16 weights are widened exactly)."""
    path = Path(path)
    bcfg = AutoConfig.from_pretrained(path)
    gcfg = GlamConfig.load(path / "glam.json")
    model = GlamModel(bcfg, gcfg).float()
    tensors = load_backbone_tensors(path)
    prefix = "model.language_model." if model.kind == "qwen3_5" else "model."
    own = model.backbone.state_dict()
    state = {}
    for k in own:
        key = prefix + k
        if key not in tensors:
            raise ValueError(f"{path / 'model.safetensors'}: missing tensor {key}")
        t = tensors[key]
        if list(t.shape) != list(own[k].shape):
            raise ValueError(f"{path / 'model.safetensors'}: tensor {key} has shape {list(t.shape)}, "
                             f"expected {list(own[k].shape)}")
        state[k] = t.float()
    model.backbone.load_state_dict(state)
    model.load_glam_state_dict(load_file(path / "glam.safetensors"), str(path / "glam.safetensors"))
    return model.eval()
