//! Full causal self-attention: q/k RMSNorm per head, (partial) RoPE, GQA, and for Qwen3.5 the
//! output gate, whose logits are interleaved with the queries per head in `q_proj`.

use crate::backend::cpu::activation::sigmoid_gate;
use crate::backend::cpu::attention::{attention_read, causal_attention, AttentionDims, ReadDims};
use crate::backend::cpu::rope::apply_rope;

use super::backbone::{Context, LayerCache, Rope};
use super::linear::Linear;
use super::norm::RmsNorm;
use super::{BackboneConfig, Family, ModelError, Weights};

pub struct Attention {
    pub(crate) q_proj: Linear,
    pub(crate) k_proj: Linear,
    pub(crate) v_proj: Linear,
    pub(crate) o_proj: Linear,
    pub(crate) q_norm: RmsNorm,
    pub(crate) k_norm: RmsNorm,
    pub(crate) heads: usize,
    pub(crate) kv_heads: usize,
    pub(crate) head_dim: usize,
    pub(crate) gated: bool,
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

    /// Steps shared by a forward and a query read: q (and gate) `[rows, heads, d]`, k, v
    /// `[rows, kv_heads, d]`, with per-head RMSNorm and RoPE applied to q and k.
    fn project(&self, x: &[f32], rows: usize, rope: &Rope) -> Projected {
        let (heads, d) = (self.heads, self.head_dim);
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
        self.q_norm.forward(&mut q);
        self.k_norm.forward(&mut k);
        apply_rope(&mut q, heads, d, rope.half, &rope.cos, &rope.sin);
        apply_rope(&mut k, self.kv_heads, d, rope.half, &rope.cos, &rope.sin);
        Projected { q, gate, k, v }
    }

    /// Output gate (Qwen3.5), then the output projection.
    fn finish(&self, mut out: Vec<f32>, gate: Option<Vec<f32>>, rows: usize) -> Vec<f32> {
        if let Some(gate) = gate {
            sigmoid_gate(&mut out, &gate);
        }
        self.o_proj.forward(&out, rows)
    }

    fn scale(&self) -> f32 {
        (self.head_dim as f64).powf(-0.5) as f32
    }

    /// `x: [B*T, hidden] -> [B*T, hidden]`; with `ctx.capture`, also the keys and values a
    /// later query read attends to.
    pub fn forward(&self, x: &[f32], ctx: &Context) -> (Vec<f32>, Option<LayerCache>) {
        let rows = ctx.batch * ctx.seq;
        let (heads, d) = (self.heads, self.head_dim);
        // 1. Projections, norms and RoPE.
        let Projected { q, gate, k, v } = self.project(x, rows, &ctx.rope);
        // 2. Causal attention over valid keys.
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
            self.scale(),
            &mut out,
        );
        // 3. Gate and output projection.
        let cache = ctx.capture.then_some(LayerCache::Attention { k, v });
        (self.finish(out, gate, rows), cache)
    }

    /// Query read: each of the `rows` tokens of `x` attends to the cached context keys and to
    /// itself, as the single next token after the context.
    pub fn read(
        &self,
        x: &[f32],
        rows: usize,
        rope: &Rope,
        ctx_k: &[f32],
        ctx_v: &[f32],
    ) -> Vec<f32> {
        let (heads, d) = (self.heads, self.head_dim);
        let Projected { q, gate, k, v } = self.project(x, rows, rope);
        let context = ctx_k.len() / (self.kv_heads * d);
        let dims = ReadDims {
            queries: rows,
            context,
            heads,
            kv_heads: self.kv_heads,
            head_dim: d,
        };
        let mut out = vec![0.0f32; rows * heads * d];
        attention_read(&q, &k, &v, ctx_k, ctx_v, dims, self.scale(), &mut out);
        self.finish(out, gate, rows)
    }
}

struct Projected {
    q: Vec<f32>,
    gate: Option<Vec<f32>>,
    k: Vec<f32>,
    v: Vec<f32>,
}
