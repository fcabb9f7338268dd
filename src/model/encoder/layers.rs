//! The pre-norm transformer encoder layer both families use: `x += attn(ln1(x))`,
//! `x += fc2(gelu(fc1(ln2(x))))`, attention with biased projections over every key (or causal,
//! CLIP's text tower).

use crate::backend::cpu::activation::Gelu;
use crate::backend::cpu::attention::AttentionDims;
use crate::backend::{Backend, Cpu};
use crate::model::linear::Linear;
use crate::model::{ModelError, Weights};

use super::config::TowerConfig;

pub struct LayerNorm<B: Backend = Cpu> {
    weight: B::Tensor,
    bias: B::Tensor,
    eps: f32,
}

impl LayerNorm {
    pub fn new(w: &Weights, dim: usize, eps: f64) -> Result<Self, ModelError> {
        Ok(Self {
            weight: w.get_f32("weight", &[dim])?,
            bias: w.get_f32("bias", &[dim])?,
            eps: eps as f32,
        })
    }

    pub(crate) fn on<B: Backend>(&self, b: &B) -> LayerNorm<B> {
        LayerNorm {
            weight: b.upload(&self.weight),
            bias: b.upload(&self.bias),
            eps: self.eps,
        }
    }
}

impl<B: Backend> LayerNorm<B> {
    pub fn forward(&self, b: &B, x: &mut B::Tensor) {
        b.layer_norm(x, &self.weight, &self.bias, self.eps);
    }

    /// The normed copy of `x`.
    pub fn normed(&self, b: &B, x: &B::Tensor) -> B::Tensor {
        let mut y = b.duplicate(x);
        self.forward(b, &mut y);
        y
    }
}

/// `fc2(gelu(fc1(x)))`.
pub struct Mlp<B: Backend = Cpu> {
    fc1: Linear<B>,
    fc2: Linear<B>,
    act: Gelu,
}

impl Mlp {
    pub fn new(cfg: &TowerConfig, w: &Weights) -> Result<Self, ModelError> {
        let (h, i) = (cfg.hidden_size, cfg.intermediate_size);
        Ok(Self {
            fc1: Linear::new(&w.pp("fc1"), i, h, true)?,
            fc2: Linear::new(&w.pp("fc2"), h, i, true)?,
            act: cfg.act,
        })
    }

    pub(crate) fn on<B: Backend>(&self, b: &B) -> Mlp<B> {
        Mlp {
            fc1: self.fc1.on(b),
            fc2: self.fc2.on(b),
            act: self.act,
        }
    }
}

impl<B: Backend> Mlp<B> {
    pub fn forward(&self, b: &B, x: &B::Tensor, rows: usize) -> B::Tensor {
        let mut h = self.fc1.forward(b, x, rows);
        b.gelu(&mut h, self.act);
        self.fc2.forward(b, &h, rows)
    }
}

/// Multi-head attention with biased q, k, v and output projections.
pub struct SelfAttention<B: Backend = Cpu> {
    pub(crate) q_proj: Linear<B>,
    pub(crate) k_proj: Linear<B>,
    pub(crate) v_proj: Linear<B>,
    pub(crate) out_proj: Linear<B>,
    heads: usize,
    head_dim: usize,
}

impl SelfAttention {
    /// `{q,k,v,out}_proj` under `w`.
    pub fn new(cfg: &TowerConfig, w: &Weights) -> Result<Self, ModelError> {
        let h = cfg.hidden_size;
        let lin = |name: &str| Linear::new(&w.pp(name), h, h, true);
        Ok(Self {
            q_proj: lin("q_proj")?,
            k_proj: lin("k_proj")?,
            v_proj: lin("v_proj")?,
            out_proj: lin("out_proj")?,
            heads: cfg.num_attention_heads,
            head_dim: cfg.head_dim(),
        })
    }

    /// From `nn.MultiheadAttention`'s packed `in_proj_weight [3h, h]` / `in_proj_bias` and its
    /// `out_proj` (SigLIP's pooling head).
    pub fn packed(cfg: &TowerConfig, w: &Weights) -> Result<Self, ModelError> {
        let h = cfg.hidden_size;
        let weight = w.get("in_proj_weight", &[3 * h, h])?.to_f32();
        let bias = w.get_f32("in_proj_bias", &[3 * h])?;
        let part = |i: usize, name: &str| Linear {
            weight: crate::tensor::Weight::from_f32(
                &format!("{name}.weight"),
                &[h, h],
                &weight[i * h * h..(i + 1) * h * h],
            ),
            bias: Some(bias[i * h..(i + 1) * h].to_vec()),
        };
        Ok(Self {
            q_proj: part(0, "q_proj"),
            k_proj: part(1, "k_proj"),
            v_proj: part(2, "v_proj"),
            out_proj: Linear::new(&w.pp("out_proj"), h, h, true)?,
            heads: cfg.num_attention_heads,
            head_dim: cfg.head_dim(),
        })
    }

    pub(crate) fn on<B: Backend>(&self, b: &B) -> SelfAttention<B> {
        SelfAttention {
            q_proj: self.q_proj.on(b),
            k_proj: self.k_proj.on(b),
            v_proj: self.v_proj.on(b),
            out_proj: self.out_proj.on(b),
            heads: self.heads,
            head_dim: self.head_dim,
        }
    }
}

impl<B: Backend> SelfAttention<B> {
    /// `queries [batch * seq, h]` attending to `keys [batch * key_len, h]` of their own
    /// sequence (`key_len == seq` when causal), every key valid (`valid`, `batch * key_len`
    /// flags).
    #[allow(clippy::too_many_arguments)]
    pub fn forward(
        &self,
        b: &B,
        queries: &B::Tensor,
        keys: &B::Tensor,
        valid: &B::Flags,
        batch: usize,
        seq: usize,
        key_len: usize,
        causal: bool,
    ) -> Result<B::Tensor, ModelError> {
        let (heads, d) = (self.heads, self.head_dim);
        let q = self.q_proj.forward(b, queries, batch * seq);
        let k = self.k_proj.forward(b, keys, batch * key_len);
        let v = self.v_proj.forward(b, keys, batch * key_len);
        let dims = if causal {
            AttentionDims::causal(batch, seq, heads, heads, d)
        } else {
            AttentionDims::full(batch, seq, key_len, heads, heads, d)
        };
        let scale = (d as f64).powf(-0.5) as f32;
        let out = b.attention(&q, &k, &v, valid, dims, scale)?;
        Ok(self.out_proj.forward(b, &out, batch * seq))
    }

    /// The value path alone, `out_proj(v_proj(x))`: attention whose weights are all on the
    /// query's own token (the dense features' recipe, `docs/encoder.md`).
    pub fn values(&self, b: &B, x: &B::Tensor, rows: usize) -> B::Tensor {
        let v = self.v_proj.forward(b, x, rows);
        self.out_proj.forward(b, &v, rows)
    }
}

pub struct EncoderLayer<B: Backend = Cpu> {
    layer_norm1: LayerNorm<B>,
    pub(crate) self_attn: SelfAttention<B>,
    layer_norm2: LayerNorm<B>,
    mlp: Mlp<B>,
}

impl EncoderLayer {
    pub fn new(cfg: &TowerConfig, w: &Weights) -> Result<Self, ModelError> {
        let (h, eps) = (cfg.hidden_size, cfg.layer_norm_eps);
        Ok(Self {
            layer_norm1: LayerNorm::new(&w.pp("layer_norm1"), h, eps)?,
            self_attn: SelfAttention::new(cfg, &w.pp("self_attn"))?,
            layer_norm2: LayerNorm::new(&w.pp("layer_norm2"), h, eps)?,
            mlp: Mlp::new(cfg, &w.pp("mlp"))?,
        })
    }

    pub(crate) fn on<B: Backend>(&self, b: &B) -> EncoderLayer<B> {
        EncoderLayer {
            layer_norm1: self.layer_norm1.on(b),
            self_attn: self.self_attn.on(b),
            layer_norm2: self.layer_norm2.on(b),
            mlp: self.mlp.on(b),
        }
    }
}

impl<B: Backend> EncoderLayer<B> {
    /// The attention block's input, normed: what the dense recipe reads in the last layer.
    pub fn attention_input(&self, b: &B, x: &B::Tensor) -> B::Tensor {
        self.layer_norm1.normed(b, x)
    }

    pub fn forward(
        &self,
        b: &B,
        x: &mut B::Tensor,
        valid: &B::Flags,
        batch: usize,
        seq: usize,
        causal: bool,
    ) -> Result<(), ModelError> {
        let h = self.attention_input(b, x);
        let attended = self
            .self_attn
            .forward(b, &h, &h, valid, batch, seq, seq, causal)?;
        b.add(x, &attended);
        let h = self.layer_norm2.normed(b, x);
        b.add(x, &self.mlp.forward(b, &h, batch * seq));
        Ok(())
    }
}

/// The layer stack of one tower.
pub struct Tower<B: Backend = Cpu> {
    pub(crate) layers: Vec<EncoderLayer<B>>,
    causal: bool,
}

impl Tower {
    /// `layers.{i}` under `w` (the tower's `encoder`).
    pub fn new(cfg: &TowerConfig, w: &Weights, causal: bool) -> Result<Self, ModelError> {
        let layers = (0..cfg.num_hidden_layers)
            .map(|i| EncoderLayer::new(cfg, &w.pp("layers").pp(i)))
            .collect::<Result<_, _>>()?;
        Ok(Self { layers, causal })
    }

    pub(crate) fn on<B: Backend>(&self, b: &B) -> Tower<B> {
        Tower {
            layers: self.layers.iter().map(|l| l.on(b)).collect(),
            causal: self.causal,
        }
    }
}

impl<B: Backend> Tower<B> {
    /// Runs every layer over `x [batch * seq, h]` in place; with `keep_last_input`, returns a
    /// copy of the last layer's input (CLIP's dense recipe reads it). With `states`, pushes each
    /// layer's input and the last output (`transformers`' `hidden_states`).
    pub fn forward(
        &self,
        b: &B,
        x: &mut B::Tensor,
        batch: usize,
        seq: usize,
        keep_last_input: bool,
        mut states: Option<&mut Vec<Vec<f32>>>,
    ) -> Result<Option<B::Tensor>, ModelError> {
        let valid = b.flags(&vec![true; batch * seq]);
        let last = self.layers.len() - 1;
        let mut last_input = None;
        for (i, layer) in self.layers.iter().enumerate() {
            if let Some(s) = states.as_deref_mut() {
                s.push(b.download(x)?);
            }
            if i == last && keep_last_input {
                last_input = Some(b.duplicate(x));
            }
            layer.forward(b, x, &valid, batch, seq, self.causal)?;
        }
        if let Some(s) = states {
            s.push(b.download(x)?);
        }
        Ok(last_input)
    }
}
