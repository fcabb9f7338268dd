#!/usr/bin/env python3
"""Build the tiny vision-language encoder checkpoints under tests/fixtures/encoder/ and record
transformers' outputs on them.

Each of tests/fixtures/encoder/<name>/ is a Hugging Face model directory written by
`save_pretrained` (config.json, model.safetensors) with a tokenizer.json made here (a word-level
vocabulary and the family's special-token template), and `cases.safetensors`:

  pixel_values [B, 3, S, S], input_ids [B, T], texts (the strings of `texts.json`)
  image_embeds       the vision tower's pooled output (SigLIP) or its projection (CLIP)
  patch_features     the dense recipe of docs/encoder.md, from the modules (bench_transformers.py)
  text_embeds        the text tower's output for input_ids
  text_embeds_tokenized  the same for texts.json through the tokenizer, padded as the
                     processors pad (SigLIP to max_position_embeddings, CLIP to the longest)
  vision.hidden_states.K, text.hidden_states.K   transformers' output_hidden_states
  rgb [2, 40, 40, 3] uint8 and rgb_wide [1, 30, 50, 3] uint8, with rgb_image_embeds,
                     rgb_patch_features (rgb then rgb_wide): the same outputs from colour images,
                     resized by PyTorch's bilinear interpolation (align_corners=False, no
                     antialiasing) to the input size and normalised with the family's mean and std

Run from the repository root with scripts/requirements.txt installed:
  python scripts/make_encoder_fixtures.py
"""
import json
import math
from pathlib import Path

import torch
from safetensors.torch import save_file
from tokenizers import Tokenizer, models, pre_tokenizers, processors
from transformers import CLIPConfig, CLIPModel, PreTrainedTokenizerFast, SiglipConfig, SiglipModel

from bench_transformers import dense_features  # the dense recipe, also what the benchmark times

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "tests" / "fixtures" / "encoder"
WORDS = ["<pad>", "<s>", "<unk>", "</s>"] + [
    "a", "the", "chair", "bed", "sofa", "toilet", "tv", "plant", "photo", "of", "in", "kitchen",
    "bedroom", "room", "red", "wooden", "near", "window", "table", "sink",
]
TEXTS = ["a photo of a chair", "the red sofa near the window", "toilet", "a wooden table in the kitchen"]


def randomize(model: torch.nn.Module, gen: torch.Generator) -> None:
    """Every parameter drawn at random (no default zeros or ones that hide a bug)."""
    with torch.no_grad():
        for name, p in model.named_parameters():
            if ("norm" in name or "layernorm" in name) and p.ndim == 1 and name.endswith("weight"):
                p.copy_(1.0 + 0.2 * torch.randn(p.shape, generator=gen))
            elif "embedding" in name or name.endswith("probe"):
                p.copy_(torch.randn(p.shape, generator=gen))
            elif p.ndim >= 2:
                p.copy_(torch.randn(p.shape, generator=gen) / math.sqrt(math.prod(p.shape[1:])))
            else:
                p.copy_(0.1 * torch.randn(p.shape, generator=gen))


def tokenizer(family: str) -> PreTrainedTokenizerFast:
    tok = Tokenizer(models.WordLevel({w: i for i, w in enumerate(WORDS)}, unk_token="<unk>"))
    tok.pre_tokenizer = pre_tokenizers.Whitespace()
    if family == "clip":
        tok.post_processor = processors.TemplateProcessing(
            single="<s> $A </s>", special_tokens=[("<s>", 1), ("</s>", 3)]
        )
    else:
        tok.post_processor = processors.TemplateProcessing(
            single="$A </s>", special_tokens=[("</s>", 3)]
        )
    return PreTrainedTokenizerFast(tokenizer_object=tok, pad_token="<pad>", unk_token="<unk>")


MEAN_STD = {
    "siglip": ([0.5, 0.5, 0.5], [0.5, 0.5, 0.5]),
    "clip": ([0.48145466, 0.4578275, 0.40821073], [0.26862954, 0.26130258, 0.27577711]),
}


def pixels_of(rgb: torch.Tensor, family: str, size: int) -> torch.Tensor:
    """uint8 [N, H, W, 3] as the engine's preprocessing makes them (docs/encoder.md)."""
    x = rgb.permute(0, 3, 1, 2).double() / 255.0
    x = torch.nn.functional.interpolate(x, size=(size, size), mode="bilinear", align_corners=False, antialias=False)
    mean, std = (torch.tensor(v, dtype=torch.float64).view(1, 3, 1, 1) for v in MEAN_STD[family])
    return ((x - mean) / std).float()


def build(name: str, family: str, vision_act: str, text_act: str, seed: int) -> None:
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    text = dict(
        vocab_size=len(WORDS), hidden_size=48, intermediate_size=80, num_hidden_layers=2,
        num_attention_heads=4, max_position_embeddings=12, hidden_act=text_act,
        eos_token_id=3, bos_token_id=1,
    )
    # SigLIP's pad_token_id stays the config's default (1), which is not the tokenizer's pad
    # token: the processor pads with the tokenizer's (<pad>, 0), as SigLIP 2's checkpoints do
    # (their config names none, the default 1 is their <eos>).
    if family == "clip":
        text["pad_token_id"] = 0
    vision = dict(
        hidden_size=64, intermediate_size=96, num_hidden_layers=3, num_attention_heads=4,
        image_size=40, patch_size=8, hidden_act=vision_act,
    )
    if family == "siglip":
        text["hidden_size"] = 64
        text["projection_size"] = 64
        model = SiglipModel(SiglipConfig(text_config=text, vision_config=vision))
    else:
        model = CLIPModel(CLIPConfig(text_config=text, vision_config=vision, projection_dim=40))
    model = model.eval()
    randomize(model, gen)
    d = OUT / name
    d.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(d)
    tok = tokenizer(family)
    tok.save_pretrained(d)  # tokenizer.json, and tokenizer_config.json naming the pad token

    pixels = torch.randn(3, 3, 40, 40, generator=gen)
    # Texts as the tokenizers end them; CLIP's pools at the end-of-text token, the second
    # text's in the middle (padding after it, which the causal tower never sees).
    ids = torch.randint(4, len(WORDS), (2, 9), generator=gen)
    ids[:, -1] = 3
    if family == "clip":
        ids[:, 0] = 1
        ids[1, 5] = 3
        ids[1, 6:] = 0
    with torch.no_grad():
        vo = model.vision_model(pixel_values=pixels, output_hidden_states=True)
        to = model.text_model(input_ids=ids, output_hidden_states=True)
        if family == "siglip":
            image_embeds, text_embeds = vo.pooler_output, to.pooler_output
            enc = tok(TEXTS, padding="max_length", max_length=text["max_position_embeddings"], return_tensors="pt")
            tokenized = model.text_model(input_ids=enc["input_ids"]).pooler_output
        else:
            image_embeds = model.visual_projection(vo.pooler_output)
            text_embeds = model.text_projection(to.pooler_output)
            enc = tok(TEXTS, padding=True, return_tensors="pt")
            out = model.text_model(input_ids=enc["input_ids"], attention_mask=enc["attention_mask"])
            tokenized = model.text_projection(out.pooler_output)
        patches = dense_features(model, family, pixels)[1]
        rgb = torch.randint(0, 256, (2, 40, 40, 3), generator=gen, dtype=torch.uint8)
        rgb_wide = torch.randint(0, 256, (1, 30, 50, 3), generator=gen, dtype=torch.uint8)
        outs = [dense_features(model, family, pixels_of(r, family, 40)) for r in (rgb, rgb_wide)]
    tensors = {
        "rgb": rgb,
        "rgb_wide": rgb_wide,
        "rgb_image_embeds": torch.cat([o[0] for o in outs]),
        "rgb_patch_features": torch.cat([o[1] for o in outs]),
        "pixel_values": pixels,
        "input_ids": ids,
        "image_embeds": image_embeds,
        "patch_features": patches,
        "text_embeds": text_embeds,
        "text_embeds_tokenized": tokenized,
        "texts_ids": enc["input_ids"],
    }
    for k, h in enumerate(vo.hidden_states):
        tensors[f"vision.hidden_states.{k}"] = h
    for k, h in enumerate(to.hidden_states):
        tensors[f"text.hidden_states.{k}"] = h
    save_file({k: v.contiguous() for k, v in tensors.items()}, d / "cases.safetensors")
    (d / "texts.json").write_text(json.dumps(TEXTS, indent=1) + "\n")
    print(name, {k: list(v.shape) for k, v in tensors.items() if "hidden" not in k})


if __name__ == "__main__":
    build("siglip", "siglip", "gelu_pytorch_tanh", "gelu_pytorch_tanh", 0)
    # The vision tower with erf GELU (LAION's CLIPs), the text tower with OpenAI's quick GELU.
    build("clip", "clip", "gelu", "quick_gelu", 1)
