"""glam.Encoder and a NavAgent that runs its own encoder, on the tiny SigLIP and CLIP checkpoints
of scripts/make_encoder_fixtures.py, against the transformers outputs recorded there."""
from __future__ import annotations

import json

import numpy as np
import pytest

import glam
from test_glam import ROOT, read_safetensors

FIXTURES = ROOT / "tests" / "fixtures" / "encoder"


@pytest.mark.parametrize("name", ["siglip", "clip"])
def test_encoder_matches_transformers_on_images_and_texts(name):
    d = FIXTURES / name
    ref = read_safetensors(d / "cases.safetensors")
    enc = glam.Encoder(str(d), backend="cpu")
    out = enc.encode_images(np.ascontiguousarray(ref["rgb"]))
    n = len(ref["rgb"])
    g = int(round(ref["rgb_patch_features"].shape[1] ** 0.5))
    assert out["embeds"].shape == (n, enc.d_f) and out["patches"].shape == (n, g, g, enc.d_f)
    assert np.abs(out["embeds"] - ref["rgb_image_embeds"][:n]).max() < 1e-4
    assert np.abs(out["patches"].reshape(n, g * g, -1) - ref["rgb_patch_features"][:n]).max() < 1e-4
    texts = json.loads((d / "texts.json").read_text())
    assert np.abs(enc.encode_text(texts) - ref["text_embeds_tokenized"]).max() < 1e-4


def test_encoder_errors_name_the_problem(tmp_path):
    with pytest.raises(ValueError, match="config.json"):
        glam.Encoder(str(tmp_path), backend="cpu")
    enc = glam.Encoder(str(FIXTURES / "clip"), backend="cpu")
    with pytest.raises(ValueError, match="images"):
        enc.encode_images(np.zeros((1, 8, 8, 4), np.uint8))
    with pytest.raises(ValueError, match="at least one"):
        enc.encode_images(np.zeros((1, 0, 8, 3), np.uint8))
    with pytest.raises(TypeError, match="uint8"):
        enc.encode_images(np.zeros((1, 8, 8, 3), np.float32))


def test_nav_agent_runs_its_encoder_on_rgb():
    sim = glam.Sim(split="val", count=1, seed=3)
    obs = sim.reset(0)
    source = f"siglip:{FIXTURES / 'siglip'}"
    agent = glam.NavAgent(None, {"agent": "frontier", "features": source, "backend": "cpu"})
    assert agent.config()["features"] == source
    given = {k: v for k, v in obs.items() if k not in ("features", "feature_stride")}
    for _ in range(3):
        action = agent.act(given)
        assert action in glam.ACTIONS
        obs = sim.step(action)
        given = {k: v for k, v in obs.items() if k not in ("features", "feature_stride")}
    assert agent.timings()["features_ms"] > 0
    no_rgb = {k: v for k, v in given.items() if k != "rgb"}
    with pytest.raises(KeyError, match="rgb"):
        agent.act(no_rgb)
    with pytest.raises(ValueError, match="features"):
        glam.NavAgent(None, {"agent": "frontier", "features": "bert:x"})
    with pytest.raises(ValueError, match="D_f"):
        glam.NavAgent(str(ROOT / "models" / "glam-tiny"), {"features": source, "backend": "cpu"})
