//! Full causal self-attention: q/k RMSNorm per head, (partial) RoPE, GQA, and for Qwen3.5 the
//! output gate, whose logits are interleaved with the queries per head in `q_proj`.

use crate::backend::cpu::attention::{AttentionDims, ReadDims};
use crate::backend::gpu::GpuError;
use crate::backend::{Backend, Cpu};

use super::context::{Context, LayerCache, Rope};
use super::norm::RmsNorm;
use crate::model::linear::Linear;
use crate::model::{BackboneConfig, Family, ModelError, Weights};

pub struct Attention<B: Backend = Cpu> {
    pub(crate) q_proj: Linear<B>,
    pub(crate) k_proj: Linear<B>,
    pub(crate) v_proj: Linear<B>,
    pub(crate) o_proj: Linear<B>,
    pub(crate) q_norm: RmsNorm<B>,
    pub(crate) k_norm: RmsNorm<B>,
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

    pub(crate) fn on<B: Backend>(&self, b: &B) -> Attention<B> {
        Attention {
            q_proj: self.q_proj.on(b),
            k_proj: self.k_proj.on(b),
            v_proj: self.v_proj.on(b),
            o_proj: self.o_proj.on(b),
            q_norm: self.q_norm.on(b),
            k_norm: self.k_norm.on(b),
            heads: self.heads,
            kv_heads: self.kv_heads,
            head_dim: self.head_dim,
            gated: self.gated,
        }
    }
}

struct Projected<T> {
    q: T,
    gate: Option<T>,
    k: T,
    v: T,
}

impl<B: Backend> Attention<B> {
    /// Steps shared by a forward and a query read: q (and gate) `[rows, heads, d]`, k, v
    /// `[rows, kv_heads, d]`, with per-head RMSNorm and RoPE applied to q and k.
    fn project(&self, b: &B, x: &B::Tensor, rows: usize, rope: &Rope<B>) -> Projected<B::Tensor> {
        let (heads, d) = (self.heads, self.head_dim);
        let q_full = self.q_proj.forward(b, x, rows);
        let (mut q, gate) = if self.gated {
            let (q, gate) = b.split_heads(&q_full, d);
            (q, Some(gate))
        } else {
            (q_full, None)
        };
        let mut k = self.k_proj.forward(b, x, rows);
        let v = self.v_proj.forward(b, x, rows);
        self.q_norm.forward(b, &mut q);
        self.k_norm.forward(b, &mut k);
        b.rope(&mut q, heads, d, rope.half, &rope.cos, &rope.sin);
        b.rope(&mut k, self.kv_heads, d, rope.half, &rope.cos, &rope.sin);
        Projected { q, gate, k, v }
    }

    /// Output gate (Qwen3.5), then the output projection.
    fn finish(&self, b: &B, mut out: B::Tensor, gate: Option<B::Tensor>, rows: usize) -> B::Tensor {
        if let Some(gate) = gate {
            b.sigmoid_gate(&mut out, &gate);
        }
        self.o_proj.forward(b, &out, rows)
    }

    fn scale(&self) -> f32 {
        (self.head_dim as f64).powf(-0.5) as f32
    }

    /// `x: [B*T, hidden] -> [B*T, hidden]`; with `ctx.capture`, also the keys and values a
    /// later query read attends to.
    pub(crate) fn forward(
        &self,
        b: &B,
        x: &B::Tensor,
        ctx: &Context<B>,
    ) -> Result<(B::Tensor, Option<LayerCache<B>>), GpuError> {
        let rows = ctx.batch * ctx.seq;
        // 1. Projections, norms and RoPE.
        let Projected { q, gate, k, v } = self.project(b, x, rows, &ctx.rope);
        // 2. Causal attention over valid keys.
        let dims =
            AttentionDims::causal(ctx.batch, ctx.seq, self.heads, self.kv_heads, self.head_dim);
        let out = b.attention(&q, &k, &v, &ctx.key_valid, dims, self.scale())?;
        // 3. Gate and output projection.
        let cache = ctx.capture.then_some(LayerCache::Attention { k, v });
        Ok((self.finish(b, out, gate, rows), cache))
    }

    /// Query read: each of the `rows` tokens of `x` attends to the cached context keys and to
    /// itself, as the single next token after the context.
    pub(crate) fn read(
        &self,
        b: &B,
        x: &B::Tensor,
        rows: usize,
        rope: &Rope<B>,
        ctx_k: &B::Tensor,
        ctx_v: &B::Tensor,
    ) -> Result<B::Tensor, GpuError> {
        let Projected { q, gate, k, v } = self.project(b, x, rows, rope);
        let dims = ReadDims {
            queries: rows,
            context: b.len(ctx_k) / (self.kv_heads * self.head_dim),
            heads: self.heads,
            kv_heads: self.kv_heads,
            head_dim: self.head_dim,
        };
        let out = b.attention_read(&q, &k, &v, ctx_k, ctx_v, dims, self.scale())?;
        Ok(self.finish(b, out, gate, rows))
    }
}
