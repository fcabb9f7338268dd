"""Query reads of a batch without copying the context cache per query: the training path.

A query token attends to its sample's context and to itself, never to another query (the reading
of docs/glam-model.md). Feeding M queries of each of B samples through `transformers` as B*M
sequences of one token, as `GlamModel.predict` does one at a time, needs the cache copied M times:
in training that copy, its gradient and the per-query recurrent states were two thirds of a step.
Here each layer reads the shared cache with the M queries of its sample at once:

- full attention: softmax over the context's keys (padding masked) and the query's own key;
- gated delta rule: from the context's state S, one step of the recurrence gives, per query,
  o = e^g S^T q + beta (v - e^g S^T k) (k . q), without forming each query's updated state;
- short convolution: the context's last inputs and the query's own.

The layers' modules (projections, norms, MLPs, rotary tables) are `transformers`' own; only the
token mixing across the cache is written here. `scripts/check_query_read.py` checks it against
the one-sequence-per-query reading, values and gradients.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from transformers.models.qwen3 import modeling_qwen3
from transformers.models.qwen3_5 import modeling_qwen3_5


def read_queries(model, cache, queries: torch.Tensor, positions: torch.Tensor,
                 context_mask: torch.Tensor) -> torch.Tensor:
    """Last hidden states `[B, M, hidden]` of queries `[B, M, hidden]` at positions `[3, B, M]`,
    each reading its sample's cache (made by the backbone on the left-padded context, whose
    `[B, T]` mask is `context_mask`) as if alone after it."""
    backbone = model.backbone
    rope = modeling_qwen3.apply_rotary_pos_emb if model.kind == "qwen3" else modeling_qwen3_5.apply_rotary_pos_emb
    cos, sin = backbone.rotary_emb(queries, positions)
    x = queries
    for i, layer in enumerate(backbone.layers[: model.text_config.num_hidden_layers]):
        h = layer.input_layernorm(x)
        if hasattr(layer, "linear_attn"):
            h = _delta_rule_read(layer.linear_attn, cache, i, h)
        else:
            h = _attention_read(layer.self_attn, cache.layers[i], h, cos, sin, context_mask, rope)
        x = x + h
        x = x + layer.mlp(layer.post_attention_layernorm(x))
    return backbone.norm(x)


def _attention_read(attn, layer_cache, x, cos, sin, context_mask, rope) -> torch.Tensor:
    b, m, _ = x.shape
    hd = attn.head_dim
    q = attn.q_proj(x)
    gated = q.shape[-1] == 2 * attn.o_proj.in_features
    if gated:
        q, gate = torch.chunk(q.view(b, m, -1, 2 * hd), 2, dim=-1)
        gate = gate.reshape(b, m, -1)
    q = attn.q_norm(q.reshape(b, m, -1, hd)).transpose(1, 2)  # [B, Hq, M, hd]
    k = attn.k_norm(attn.k_proj(x).view(b, m, -1, hd)).transpose(1, 2)  # [B, Hkv, M, hd]
    v = attn.v_proj(x).view(b, m, -1, hd).transpose(1, 2)
    q, k = rope(q, k, cos, sin)
    groups = q.shape[1] // k.shape[1]
    keys = layer_cache.keys.repeat_interleave(groups, dim=1)  # [B, Hq, T, hd]
    values = layer_cache.values.repeat_interleave(groups, dim=1)
    k, v = k.repeat_interleave(groups, dim=1), v.repeat_interleave(groups, dim=1)
    ctx = torch.matmul(q, keys.transpose(2, 3)) * attn.scaling  # [B, Hq, M, T]
    ctx = ctx.masked_fill(~context_mask.bool()[:, None, None, :], float("-inf"))
    own = (q * k).sum(-1, keepdim=True) * attn.scaling  # [B, Hq, M, 1]
    w = torch.softmax(torch.cat([ctx, own], dim=-1), dim=-1, dtype=torch.float32).to(q.dtype)
    out = torch.matmul(w[..., :-1], values) + w[..., -1:] * v  # [B, Hq, M, hd]
    out = out.transpose(1, 2).reshape(b, m, -1)
    if gated:
        out = out * torch.sigmoid(gate)
    return attn.o_proj(out)


def _delta_rule_read(net, cache, layer: int, x) -> torch.Tensor:
    b, m, _ = x.shape
    conv_state = cache.get_conv_state(layer, state_idx=0)  # [B, C, S]
    state = cache.get_recurrent_state(layer, state_idx=0).float()  # [B, Hv, dk, dv]
    w = net.conv1d.weight.squeeze(1)  # [C, K]
    k_size = w.shape[1]
    # The convolution's window: the context's last K - 1 inputs, then the query's own.
    past = (conv_state[:, :, -(k_size - 1):] * w[None, :, :-1]).sum(-1)  # [B, C]
    mixed = net.in_proj_qkv(x) * w[:, -1] + past[:, None, :]
    if net.conv1d.bias is not None:
        mixed = mixed + net.conv1d.bias
    mixed = F.silu(mixed)
    q, k, v = torch.split(mixed, [net.key_dim, net.key_dim, net.value_dim], dim=-1)
    q = q.reshape(b, m, -1, net.head_k_dim)
    k = k.reshape(b, m, -1, net.head_k_dim)
    v = v.reshape(b, m, -1, net.head_v_dim).float()
    z = net.in_proj_z(x).reshape(b, m, -1, net.head_v_dim)
    beta = net.in_proj_b(x).sigmoid().float()[..., None]  # [B, M, Hv, 1]
    g = -net.A_log.float().exp() * F.softplus(net.in_proj_a(x).float() + net.dt_bias)
    rep = net.num_v_heads // net.num_k_heads
    q = modeling_qwen3_5.l2norm(q.repeat_interleave(rep, dim=2).float(), dim=-1, eps=1e-6)
    k = modeling_qwen3_5.l2norm(k.repeat_interleave(rep, dim=2).float(), dim=-1, eps=1e-6)
    q = q / (q.shape[-1] ** 0.5)
    decay = g.exp()[..., None]  # [B, M, Hv, 1]
    s_q = torch.einsum("bhkv,bmhk->bmhv", state, q)
    s_k = torch.einsum("bhkv,bmhk->bmhv", state, k)
    delta = (v - decay * s_k) * beta
    out = decay * s_q + delta * (k * q).sum(-1, keepdim=True)  # [B, M, Hv, dv]
    out = net.norm(out.to(x.dtype).reshape(-1, net.head_v_dim), z.reshape(-1, net.head_v_dim))
    return net.out_proj(out.reshape(b, m, -1))
