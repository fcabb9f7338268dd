"""GlamModel: a transformers backbone plus the GLaM inputs, queries and heads.

`predict` follows docs/glam-model.md, "Query reading", literally: the backbone runs on the
context with `use_cache=True`, then every query token is fed alone with a deep copy of that cache.
"""
from __future__ import annotations

import copy
import math

import torch
from torch import nn
from transformers import Qwen3Config, Qwen3Model, Qwen3_5Config, Qwen3_5TextConfig, Qwen3_5TextModel

from .config import TOKEN_KINDS, GlamConfig
from .tokens import ContextLayout, context_layout, visual_query_positions, waypoint_query_positions
from .waypoint import decode, make_decoder, make_encoder

# glam.safetensors names, without the "glam." prefix, and their shapes.
def glam_tensor_shapes(cfg: GlamConfig, hidden: int) -> dict:
    return {
        "map_in.weight": [hidden, cfg.d_f + cfg.cell_channels], "map_in.bias": [hidden],
        "pose_in.weight": [hidden, 4], "pose_in.bias": [hidden],
        "hist_embed": [cfg.h, hidden],
        "query_v": [cfg.f, hidden],
        "query_w": [cfg.f, hidden],
        "map_head.weight": [cfg.d_f, hidden], "map_head.bias": [cfg.d_f],
        "waypoint_head.weight": [cfg.d_w, hidden], "waypoint_head.bias": [cfg.d_w],
        "waypoint_encoder.0.weight": [cfg.d_a, 4], "waypoint_encoder.0.bias": [cfg.d_a],
        "waypoint_encoder.2.weight": [cfg.d_w, cfg.d_a], "waypoint_encoder.2.bias": [cfg.d_w],
        "waypoint_encoder.3.weight": [cfg.d_w], "waypoint_encoder.3.bias": [cfg.d_w],
        "waypoint_decoder.0.weight": [cfg.d_a, cfg.d_w], "waypoint_decoder.0.bias": [cfg.d_a],
        "waypoint_decoder.2.weight": [4, cfg.d_a], "waypoint_decoder.2.bias": [4],
    }


class MultiSectionRotary(nn.Module):
    """Interleaved multi-section RoPE for a `qwen3` backbone, over the full head width.

    Mirrors `Qwen3_5TextRotaryEmbedding.recomposition_frequencies`: frequency j takes row 1 if
    `j % 3 == 1 and j < 3*s1`, row 2 if `j % 3 == 2 and j < 3*s2`, else row 0. Accepts
    `[3, B, T]` position ids (a `[B, T]` tensor means the same row three times) and returns cos/sin
    `[B, T, head_dim]` laid out as Qwen3's `rotate_half` expects (the half repeated twice).
    """

    def __init__(self, inv_freq: torch.Tensor, attention_scaling: float, mrope_section: list[int]):
        super().__init__()
        self.inv_freq = nn.Buffer(inv_freq.detach().clone().float(), persistent=False)
        self.attention_scaling = attention_scaling
        self.mrope_section = list(mrope_section)

    @torch.no_grad()
    def forward(self, x, position_ids):
        if position_ids.ndim == 2:
            position_ids = position_ids[None].expand(3, -1, -1)
        if position_ids.ndim != 3 or position_ids.shape[0] != 3:
            raise ValueError(f"MultiSectionRotary: position ids must be [3, B, T], found {list(position_ids.shape)}")
        freqs = position_ids[..., None].float() * self.inv_freq.to(device=x.device, dtype=torch.float)  # [3,B,T,half]
        out = freqs[0].clone()
        for row in (1, 2):
            idx = slice(row, 3 * self.mrope_section[row], 3)
            out[..., idx] = freqs[row, ..., idx]
        emb = torch.cat((out, out), dim=-1)
        cos = emb.cos() * self.attention_scaling
        sin = emb.sin() * self.attention_scaling
        return cos.to(dtype=x.dtype), sin.to(dtype=x.dtype)


def backbone_kind(config) -> str:
    mt = getattr(config, "model_type", None)
    if mt in ("qwen3", "qwen3_5_text", "qwen3_5"):
        return mt
    raise ValueError(f"unsupported backbone model_type {mt!r} (expected qwen3, qwen3_5 or qwen3_5_text)")


def text_config(config):
    """The text config of the backbone (the nested text_config of a multimodal qwen3_5 config)."""
    return config.text_config if backbone_kind(config) == "qwen3_5" else config


class GlamModel(nn.Module):
    def __init__(self, backbone_config, glam_config: GlamConfig):
        super().__init__()
        self.kind = backbone_kind(backbone_config)
        self.backbone_config = backbone_config
        self.cfg = glam_config
        tcfg = text_config(backbone_config)
        self.text_config = tcfg
        hidden = tcfg.hidden_size
        self.hidden = hidden

        if self.kind == "qwen3":
            if glam_config.mrope_section is None:
                raise ValueError("glam.json: mrope_section is required for a qwen3 backbone")
            self.backbone = Qwen3Model(tcfg)
            rot = self.backbone.rotary_emb
            self.backbone.rotary_emb = MultiSectionRotary(rot.inv_freq, rot.attention_scaling,
                                                          glam_config.mrope_section)
        else:
            self.backbone = Qwen3_5TextModel(tcfg)
            if glam_config.mrope_section is not None:
                self.backbone.rotary_emb.mrope_section = list(glam_config.mrope_section)
        self.mrope_section = list(glam_config.mrope_section if glam_config.mrope_section is not None
                                  else self.backbone.rotary_emb.mrope_section)

        c = glam_config
        self.map_in = nn.Linear(c.d_f + c.cell_channels, hidden)
        self.pose_in = nn.Linear(4, hidden)
        self.hist_embed = nn.Parameter(torch.zeros(c.h, hidden))
        self.query_v = nn.Parameter(torch.zeros(c.f, hidden))
        self.query_w = nn.Parameter(torch.zeros(c.f, hidden))
        self.map_head = nn.Linear(hidden, c.d_f)
        self.waypoint_head = nn.Linear(hidden, c.d_w)
        self.waypoint_encoder = make_encoder(c.d_a, c.d_w)
        self.waypoint_decoder = make_decoder(c.d_w, c.d_a)
        self.eval()

    # ---- glam.safetensors ------------------------------------------------------------------
    def glam_state_dict(self) -> dict:
        """The glam.safetensors tensors (f32), named `glam.<name>`."""
        own = {k: v for k, v in self.state_dict().items() if not k.startswith("backbone.")}
        expected = glam_tensor_shapes(self.cfg, self.hidden)
        assert set(own) == set(expected), (sorted(own), sorted(expected))
        return {f"glam.{k}": v.detach().float().contiguous() for k, v in own.items()}

    def load_glam_state_dict(self, tensors: dict, source: str = "glam.safetensors") -> None:
        expected = glam_tensor_shapes(self.cfg, self.hidden)
        own = dict(self.named_parameters())
        for name, shape in expected.items():
            key = f"glam.{name}"
            if key not in tensors:
                raise ValueError(f"{source}: missing tensor {key} (expected shape {shape})")
            t = tensors[key]
            if list(t.shape) != shape:
                raise ValueError(f"{source}: tensor {key} has shape {list(t.shape)}, expected {shape}")
            with torch.no_grad():
                own[name].copy_(t.float())
        extra = sorted(set(tensors) - {f"glam.{k}" for k in expected})
        if extra:
            raise ValueError(f"{source}: unexpected tensor(s) {extra}")

    # ---- inputs ----------------------------------------------------------------------------
    def validate(self, s: dict) -> None:
        """The checks of docs/glam-model.md, "One sample"; each failure names the tensor."""
        c = self.cfg
        hn = c.h * c.n

        def shape(name, want):
            got = list(s[name].shape)
            if got != want:
                raise ValueError(f"{name}: expected shape {want}, found {got}")

        for name in ("map_features", "map_coords", "map_mask", "goal_ids", "pose", "query_coords"):
            if name not in s:
                raise ValueError(f"{name}: missing")
        shape("map_features", [hn, c.d_f])
        shape("map_coords", [hn, 3])
        shape("map_mask", [hn])
        if c.levels is None:
            if s.get("map_cells") is not None:
                raise ValueError("map_cells: given to a token_order_version 1 model, whose tokens have no cells")
        else:
            if s.get("map_cells") is None:
                raise ValueError(f"map_cells: missing (expected shape [{hn}, 2]: a token_order_version 2 model)")
            shape("map_cells", [hn, 2])
            valid = s["map_mask"].to(torch.bool)
            cells = s["map_cells"].to(torch.int64)[valid]
            if cells.numel() and (int(cells.min()) < 0 or int(cells[:, 0].max()) > c.levels
                                  or int(cells[:, 1].max()) >= TOKEN_KINDS):
                raise ValueError(f"map_cells: a valid slot's (level, kind) is outside level 0..={c.levels}, "
                                 f"kind 0..{TOKEN_KINDS - 1}")
        if s["goal_ids"].ndim != 1:
            raise ValueError(f"goal_ids: expected shape [G], found {list(s['goal_ids'].shape)}")
        g = s["goal_ids"].shape[0]
        if s.get("goal_mask") is not None:
            shape("goal_mask", [g])
        shape("pose", [4])
        qc = s["query_coords"]
        if qc.ndim != 3 or qc.shape[0] != c.f or qc.shape[2] != 3 or qc.shape[1] < 1:
            raise ValueError(f"query_coords: expected shape [{c.f}, Q >= 1, 3], found {list(qc.shape)}")
        for name in ("map_coords", "query_coords"):
            if int(s[name].abs().max()) > c.max_abs_coord:
                raise ValueError(f"{name}: a coordinate exceeds max_abs_coord {c.max_abs_coord}")
        for name in ("map_features", "pose"):
            if not bool(torch.isfinite(s[name]).all()):
                raise ValueError(f"{name}: not finite")
        for name in ("map_mask", "goal_mask"):
            if s.get(name) is not None and not bool(((s[name] == 0) | (s[name] == 1)).all()):
                raise ValueError(f"{name}: values must be 0 or 1")
        gm = s.get("goal_mask")
        n_goal = g if gm is None else int(gm.sum())
        if n_goal == 0 and int(s["map_mask"].sum()) == 0:
            raise ValueError("map_mask, goal_mask: no valid goal token and no valid map token (empty context)")
        ids = s["goal_ids"]
        if g and (int(ids.min()) < 0 or int(ids.max()) >= self.text_config.vocab_size):
            raise ValueError(f"goal_ids: an id is outside the vocabulary [0, {self.text_config.vocab_size})")

    def layout(self, s: dict) -> ContextLayout:
        return context_layout(s["map_coords"], s["map_mask"], s["goal_ids"], s.get("goal_mask"),
                              self.cfg.h, self.cfg.n)

    def context_embeddings(self, s: dict, lay: ContextLayout) -> torch.Tensor:
        """`[T, hidden]`: goal token embeddings, pose token, map tokens, in the layout's order."""
        goal = self.backbone.embed_tokens(lay.goal_ids)
        dtype = self.pose_in.weight.dtype  # the model's: f32, or bf16 for its bf16 yardstick
        pose = self.pose_in(s["pose"].to(dtype)[None])
        feats = s["map_features"].to(dtype)[lay.map_slots]
        if self.cfg.levels is not None:
            # Version 2: the cell's one-hot level and kind after the feature.
            cells = s["map_cells"].to(torch.int64)[lay.map_slots]
            level = nn.functional.one_hot(cells[:, 0], self.cfg.levels + 1)
            kind = nn.functional.one_hot(cells[:, 1], TOKEN_KINDS)
            feats = torch.cat([feats, level.to(dtype), kind.to(dtype)], dim=1)
        maps = self.map_in(feats) + self.hist_embed[lay.map_steps]
        return torch.cat([goal, pose, maps], dim=0)

    def query_tokens(self, s: dict, lay: ContextLayout):
        """Visual query tokens `[F*Q, hidden]` with positions `[3, F*Q]` (f-major), waypoint query
        tokens `[F, hidden]` with positions `[3, F]`."""
        f, qn = s["query_coords"].shape[0], s["query_coords"].shape[1]
        vis = self.query_v[:, None, :].expand(f, qn, -1).reshape(f * qn, -1)
        vis_pos = visual_query_positions(s["query_coords"], lay.p0).reshape(3, f * qn)
        return vis, vis_pos, self.query_w, waypoint_query_positions(f, lay.p0)

    # ---- backbone --------------------------------------------------------------------------
    def run_backbone(self, embeds: torch.Tensor, positions: torch.Tensor, cache=None, use_cache=True):
        """One backbone call on `[T, hidden]` embeddings at `[3, T]` positions (batch of one)."""
        kwargs = {}
        if self.kind == "qwen3" and cache is None and not use_cache:
            # Workaround for qwen3 only: with no attention mask and no cache, transformers'
            # create_causal_mask reads `position_ids` to detect packed sequences, which breaks on
            # 3-row ids (and would cut the sequence where positions are not consecutive). An
            # explicit all-ones mask skips that detection; the mask is then plain causal. Calls
            # with a cache (every call of `predict`) never take that branch.
            kwargs["attention_mask"] = torch.ones(1, embeds.shape[0], dtype=torch.long)
        out = self.backbone(inputs_embeds=embeds[None], position_ids=positions[:, None, :],
                            past_key_values=cache, use_cache=use_cache, **kwargs)
        return out.last_hidden_state[0], out.past_key_values

    def heads(self, vis_h: torch.Tensor, wp_h: torch.Tensor, f: int, qn: int) -> dict:
        future_map = self.map_head(vis_h).reshape(f, qn, self.cfg.d_f)
        latents = self.waypoint_head(wp_h)
        u = self.waypoint_decoder(latents)
        return {
            "future_map": future_map,
            "waypoint_latents": latents,
            "waypoints": decode(u, self.cfg.s_x, self.cfg.s_y),
        }

    @torch.no_grad()
    def predict(self, s: dict, validate: bool = True) -> dict:
        """future_map [F, Q, D_f], waypoint_latents [F, D_w], waypoints [F, 3] of one sample."""
        if validate:
            self.validate(s)
        lay = self.layout(s)
        ctx = self.context_embeddings(s, lay)
        _, cache = self.run_backbone(ctx, lay.positions, use_cache=True)
        vis, vis_pos, wq, wq_pos = self.query_tokens(s, lay)
        f, qn = s["query_coords"].shape[0], s["query_coords"].shape[1]

        def read(tok, pos):
            h, _ = self.run_backbone(tok[None], pos[:, None], cache=copy.deepcopy(cache), use_cache=True)
            return h[0]

        vis_h = torch.stack([read(vis[i], vis_pos[:, i]) for i in range(vis.shape[0])])
        wp_h = torch.stack([read(wq[i], wq_pos[:, i]) for i in range(wq.shape[0])])
        return self.heads(vis_h, wp_h, f, qn)

    @torch.no_grad()
    def predict_full_sequence(self, s: dict) -> dict:
        """Cross-check of `predict` without a cache: each query appended to the context and the whole
        sequence run causally in one call, reading the last position."""
        lay = self.layout(s)
        ctx = self.context_embeddings(s, lay)
        vis, vis_pos, wq, wq_pos = self.query_tokens(s, lay)
        f, qn = s["query_coords"].shape[0], s["query_coords"].shape[1]

        def read(tok, pos):
            emb = torch.cat([ctx, tok[None]], dim=0)
            p = torch.cat([lay.positions, pos[:, None]], dim=1)
            h, _ = self.run_backbone(emb, p, cache=None, use_cache=False)
            return h[-1]

        vis_h = torch.stack([read(vis[i], vis_pos[:, i]) for i in range(vis.shape[0])])
        wp_h = torch.stack([read(wq[i], wq_pos[:, i]) for i in range(wq.shape[0])])
        return self.heads(vis_h, wp_h, f, qn)


SAMPLE_KEYS = ("map_features", "map_coords", "map_mask", "map_cells", "goal_ids", "goal_mask", "pose", "query_coords")
TARGET_KEYS = ("target_map", "target_mask", "target_waypoints", "waypoint_mask")


def split_batch(batch: dict, b: int) -> tuple[dict, dict | None]:
    """Sample b of a batched IN dict (leading dim B) and its targets (None if the batch has none)."""
    s = {k: batch[k][b] for k in SAMPLE_KEYS if k in batch}
    t = {k: batch[k][b] for k in TARGET_KEYS} if all(k in batch for k in TARGET_KEYS) else None
    return s, t


def predict_batch(model: GlamModel, batch: dict) -> dict:
    """Run `predict` (and `scores` when targets are present) on each sample of a batched IN dict."""
    from .loss import scores, scores_to_tensors

    nb = batch["map_features"].shape[0]
    outs, scs = [], []
    for b in range(nb):
        s, t = split_batch(batch, b)
        o = model.predict(s)
        outs.append(o)
        if t is not None:
            scs.append(scores(o, t, model.cfg, model.waypoint_encoder))
    ref = {k: torch.stack([o[k] for o in outs]).float().contiguous()
           for k in ("future_map", "waypoint_latents", "waypoints")}
    if scs:
        ref.update(scores_to_tensors(scs))
    return ref
