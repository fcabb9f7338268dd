//! Full causal self-attention: q/k RMSNorm per head, (partial) RoPE, GQA, and for Qwen3.5 the
//! output gate, whose logits are interleaved with the queries per head in `q_proj`.

use crate::backend::cpu::activation::sigmoid_gate;
use crate::backend::cpu::attention::{causal_attention, AttentionDims};
use crate::backend::cpu::rope::apply_rope;

use super::backbone::Context;
use super::linear::Linear;
use super::norm::RmsNorm;
use super::{BackboneConfig, Family, ModelError, Weights};

pub struct Attention {
    q_proj: Linear,
    k_proj: Linear,
    v_proj: Linear,
    o_proj: Linear,
    q_norm: RmsNorm,
    k_norm: RmsNorm,
    heads: usize,
    kv_heads: usize,
    head_dim: usize,
    gated: bool,
}

impl Attention {
    pub fn new(cfg: &BackboneConfig, w: &Weights) -> Result<Self, ModelError> {
        let (h, d) = (cfg.hidden_size, cfg.head_dim);
        let (heads, kv_heads) = (cfg.num_attention_heads, cfg.num_key_value_heads);
        let gated = cfg.family == Family::Qwen3_5;
        let q_width = heads * d * if gated { 2 } else { 1 };
        let bias = cfg.attention_bias;
        Ok(Self {
            q_proj: Linear::new(&w.pp("q_proj"), q_width, h, bias)?,
            k_proj: Linear::new(&w.pp("k_proj"), kv_heads * d, h, bias)?,
            v_proj: Linear::new(&w.pp("v_proj"), kv_heads * d, h, bias)?,
            o_proj: Linear::new(&w.pp("o_proj"), h, heads * d, bias)?,
            q_norm: RmsNorm::new(&w.pp("q_norm"), d, cfg.rms_norm_eps, cfg.norm_offset())?,
            k_norm: RmsNorm::new(&w.pp("k_norm"), d, cfg.rms_norm_eps, cfg.norm_offset())?,
            heads,
            kv_heads,
            head_dim: d,
            gated,
        })
    }

    /// `x: [B*T, hidden] -> [B*T, hidden]`.
    pub fn forward(&self, x: &[f32], ctx: &Context) -> Vec<f32> {
        let rows = ctx.batch * ctx.seq;
        let (heads, d) = (self.heads, self.head_dim);
        // 1. Projections: q (and gate) [B*T, heads, d], k, v [B*T, kv_heads, d].
        let q_full = self.q_proj.forward(x, rows);
        let (mut q, gate) = if self.gated {
            let mut q = Vec::with_capacity(rows * heads * d);
            let mut gate = Vec::with_capacity(rows * heads * d);
            for head in q_full.chunks_exact(2 * d) {
                q.extend_from_slice(&head[..d]);
                gate.extend_from_slice(&head[d..]);
            }
            (q, Some(gate))
        } else {
            (q_full, None)
        };
        let mut k = self.k_proj.forward(x, rows);
        let v = self.v_proj.forward(x, rows);
        // 2. Per-head RMSNorm, then RoPE on the first rotary features.
        self.q_norm.forward(&mut q);
        self.k_norm.forward(&mut k);
        apply_rope(&mut q, heads, d, ctx.rope_half, &ctx.cos, &ctx.sin);
        apply_rope(&mut k, self.kv_heads, d, ctx.rope_half, &ctx.cos, &ctx.sin);
        // 3. Causal attention over valid keys.
        let dims = AttentionDims {
            batch: ctx.batch,
            seq: ctx.seq,
            heads,
            kv_heads: self.kv_heads,
            head_dim: d,
        };
        let mut out = vec![0.0f32; rows * heads * d];
        causal_attention(
            &q,
            &k,
            &v,
            ctx.valid.as_deref(),
            dims,
            (d as f64).powf(-0.5) as f32,
            &mut out,
        );
        // 4. Output gate (Qwen3.5), then the output projection.
        if let Some(gate) = gate {
            sigmoid_gate(&mut out, &gate);
        }
        self.o_proj.forward(&out, rows)
    }
}
