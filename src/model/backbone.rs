//! The decoder stack both families share: embeddings, `L` pre-norm residual layers (each a token
//! mixer and a SwiGLU MLP), the final norm, and the (possibly tied) LM head.
//!
//! | family | mixer per layer | norms | attention |
//! |---|---|---|---|
//! | `qwen3` | full attention | `w * x_hat` | q/k norm, full RoPE |
//! | `qwen3_5` | `layer_types`: Gated DeltaNet or full attention | `(1 + w) * x_hat` | q/k norm, output gate, partial multi-section RoPE |

use std::path::Path;

use crate::backend::cpu::embedding::embedding;
use crate::backend::cpu::matmul::linear;
use crate::backend::cpu::rope::{frequency_rows, inv_freq, rope_tables};
use crate::tensor::{Checkpoint, Tensor, Weight};

use super::attention::Attention;
use super::config::config_path;
use super::gated_deltanet::GatedDeltaNet;
use super::input::Batch;
use super::mlp::Mlp;
use super::norm::RmsNorm;
use super::{BackboneConfig, BackboneInput, LayerKind, ModelError, Tokens, Weights};

/// RoPE tables `[tokens, half]` for the tokens of one call.
pub(crate) struct Rope {
    pub half: usize,
    pub cos: Vec<f32>,
    pub sin: Vec<f32>,
}

/// Per-call state every layer reads: sizes, key validity, RoPE tables, and whether to keep
/// what a later query read needs.
pub(crate) struct Context {
    pub batch: usize,
    pub seq: usize,
    pub valid: Option<Vec<bool>>,
    pub rope: Rope,
    pub capture: bool,
}

/// What one layer keeps of a context for query reading.
pub(crate) enum LayerCache {
    /// Keys (after norm and RoPE) and values, `[T, kv_heads, head_dim]`.
    Attention { k: Vec<f32>, v: Vec<f32> },
    /// The last `K - 1` conv inputs `[K - 1, conv_dim]` and the final state `[nv, dk, dv]`.
    DeltaNet { window: Vec<f32>, state: Vec<f32> },
}

/// A processed context: every layer's cache. Queries read it without changing it, so any
/// number of them can be answered, now or later, from one context forward.
pub struct ContextCache {
    pub(crate) layers: Vec<LayerCache>,
    /// The backbone instance that made it (see `MODEL_IDS`).
    model: u64,
    /// Tokens in the context.
    pub len: usize,
}

pub(crate) enum Mixer {
    Attention(Attention),
    GatedDeltaNet(GatedDeltaNet),
}

pub(crate) struct DecoderLayer {
    pub(crate) input_layernorm: RmsNorm,
    pub(crate) mixer: Mixer,
    pub(crate) post_attention_layernorm: RmsNorm,
    pub(crate) mlp: Mlp,
}

impl DecoderLayer {
    fn new(cfg: &BackboneConfig, kind: LayerKind, w: &Weights) -> Result<Self, ModelError> {
        let mixer = match (kind, &cfg.linear) {
            (LayerKind::FullAttention, _) => {
                Mixer::Attention(Attention::new(cfg, &w.pp("self_attn"))?)
            }
            (LayerKind::LinearAttention, Some(lin)) => {
                Mixer::GatedDeltaNet(GatedDeltaNet::new(cfg, lin, &w.pp("linear_attn"))?)
            }
            (LayerKind::LinearAttention, None) => {
                unreachable!("the config parser requires linear_* fields for linear layers")
            }
        };
        let (h, eps, off) = (cfg.hidden_size, cfg.rms_norm_eps, cfg.norm_offset());
        Ok(Self {
            input_layernorm: RmsNorm::new(&w.pp("input_layernorm"), h, eps, off)?,
            mixer,
            post_attention_layernorm: RmsNorm::new(&w.pp("post_attention_layernorm"), h, eps, off)?,
            mlp: Mlp::new(cfg, &w.pp("mlp"))?,
        })
    }

    /// `h = h + mixer(norm(h)); h = h + mlp(norm(h))`, in place on `[B*T, hidden]`.
    fn forward(&self, h: &mut [f32], ctx: &Context) -> Option<LayerCache> {
        let mut cache = None;
        self.residual(h, ctx.batch * ctx.seq, |x| {
            let (y, c) = match &self.mixer {
                Mixer::Attention(a) => a.forward(x, ctx),
                Mixer::GatedDeltaNet(d) => d.forward(x, ctx),
            };
            cache = c;
            y
        });
        cache
    }

    /// The same residual block for `rows` query tokens, each reading `cache` alone.
    fn read(&self, h: &mut [f32], rows: usize, rope: &Rope, cache: &LayerCache) {
        self.residual(h, rows, |x| match (&self.mixer, cache) {
            (Mixer::Attention(a), LayerCache::Attention { k, v }) => a.read(x, rows, rope, k, v),
            (Mixer::GatedDeltaNet(d), LayerCache::DeltaNet { window, state }) => {
                d.read(x, rows, window, state)
            }
            _ => unreachable!("a cache is built by the same layer that reads it"),
        });
    }

    fn residual(&self, h: &mut [f32], rows: usize, mixer: impl FnOnce(&[f32]) -> Vec<f32>) {
        let mut x = h.to_vec();
        self.input_layernorm.forward(&mut x);
        let y = mixer(&x);
        h.iter_mut().zip(&y).for_each(|(a, b)| *a += b);
        x.copy_from_slice(h);
        self.post_attention_layernorm.forward(&mut x);
        let y = self.mlp.forward(&x, rows);
        h.iter_mut().zip(&y).for_each(|(a, b)| *a += b);
    }
}

/// What a backbone call returns.
#[derive(Debug)]
pub struct BackboneOutput {
    /// `[B, T, hidden]`, after the final norm.
    pub last_hidden_state: Tensor,
    /// With `all_layers`: `hidden_states[0]` the embeddings, `[k]` the output of layer `k`, and
    /// `[L]` the normed final state, as `transformers` numbers them.
    pub hidden_states: Vec<Tensor>,
    /// With `logits`: `[B, T, vocab]`.
    pub logits: Option<Tensor>,
}

/// A Qwen3 or Qwen3.5 text backbone on the CPU.
pub struct Backbone {
    pub config: BackboneConfig,
    pub(crate) embed_tokens: Weight,
    pub(crate) layers: Vec<DecoderLayer>,
    pub(crate) norm: RmsNorm,
    pub(crate) lm_head: Weight,
    pub(crate) inv_freq: Vec<f32>,
    pub(crate) freq_rows: Vec<usize>,
    weight_bytes: usize,
    /// Tells this instance's context caches from other models'.
    id: u64,
}

/// Identities of backbone instances, so a cache is only read by the model that made it.
pub(crate) static MODEL_IDS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

impl Backbone {
    /// Loads `dir/config.json` and the checkpoint beside it.
    pub fn load(dir: &Path) -> Result<Self, ModelError> {
        let config = BackboneConfig::from_file(&config_path(dir))?;
        let ckpt = Checkpoint::open(dir)?;
        ckpt.check_finite()?;
        Self::new(config, &Weights::new(&ckpt))
    }

    /// Builds the backbone from a parsed config and checkpoint weights. Text weights are found under
    /// `model.language_model.` (multimodal Qwen3.5 files) or `model.`; vision and MTP tensors
    /// are ignored; without `lm_head.weight` the head is tied to the embeddings.
    pub fn new(config: BackboneConfig, root: &Weights) -> Result<Self, ModelError> {
        let text = if root.contains("model.language_model.embed_tokens.weight") {
            root.pp("model").pp("language_model")
        } else {
            root.pp("model")
        };
        let (v, h) = (config.vocab_size, config.hidden_size);
        let embed_tokens = text.pp("embed_tokens").get("weight", &[v, h])?;
        let layers = config
            .layer_types
            .iter()
            .enumerate()
            .map(|(i, &kind)| DecoderLayer::new(&config, kind, &text.pp("layers").pp(i)))
            .collect::<Result<Vec<_>, _>>()?;
        let norm = RmsNorm::new(
            &text.pp("norm"),
            h,
            config.rms_norm_eps,
            config.norm_offset(),
        )?;
        let lm_head = if root.contains("lm_head.weight") {
            root.pp("lm_head").get("weight", &[v, h])?
        } else {
            embed_tokens.clone()
        };
        let rot = config.rotary_dim();
        Ok(Self {
            inv_freq: inv_freq(config.rope_theta, rot),
            freq_rows: frequency_rows(rot / 2, config.mrope_section),
            config,
            embed_tokens,
            layers,
            norm,
            lm_head,
            weight_bytes: root.used_bytes(),
            id: MODEL_IDS.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
        })
    }

    /// Bytes of checkpoint tensors the backbone reads, in their stored dtypes (half-precision
    /// tensors stay half-size in memory).
    pub fn weight_bytes(&self) -> usize {
        self.weight_bytes
    }

    /// Makes multi-section RoPE use `sections` (a `qwen3` backbone inside GLaM, whose
    /// `glam.json` gives them).
    pub fn set_mrope_section(&mut self, sections: [usize; 3]) {
        self.freq_rows = frequency_rows(self.inv_freq.len(), Some(sections));
        self.config.mrope_section = Some(sections);
    }

    pub(crate) fn rope(&self, positions: [&[i64]; 3]) -> Rope {
        let (cos, sin) = rope_tables(positions, &self.inv_freq, &self.freq_rows);
        Rope {
            half: self.inv_freq.len(),
            cos,
            sin,
        }
    }

    /// Embeddings of token ids, `[ids.len(), hidden]`. Ids must be inside the vocabulary.
    pub fn embed(&self, ids: &[usize]) -> Vec<f32> {
        let mut e = vec![0.0f32; ids.len() * self.config.hidden_size];
        embedding(&self.embed_tokens, ids, &mut e);
        e
    }

    /// Runs one context `[T, hidden]` (three position rows of T) causally and keeps what query
    /// reading needs. Returns the final-normed hidden states and the cache.
    pub fn prefill(&self, embeds: Vec<f32>, positions: [&[i64]; 3]) -> (Vec<f32>, ContextCache) {
        let seq = positions[0].len();
        let ctx = Context {
            batch: 1,
            seq,
            valid: None,
            rope: self.rope(positions),
            capture: true,
        };
        let mut hidden = embeds;
        let layers = self
            .layers
            .iter()
            .filter_map(|l| l.forward(&mut hidden, &ctx))
            .collect();
        self.norm.forward(&mut hidden);
        (
            hidden,
            ContextCache {
                layers,
                len: seq,
                model: self.id,
            },
        )
    }

    /// Reads `[M, hidden]` query tokens (three position rows of M), each as the single next
    /// token after the cached context, alone: queries never see one another. Returns their
    /// final-normed hidden states `[M, hidden]`.
    pub fn read(
        &self,
        cache: &ContextCache,
        embeds: Vec<f32>,
        positions: [&[i64]; 3],
    ) -> Result<Vec<f32>, ModelError> {
        if cache.model != self.id {
            return Err(ModelError::input(
                "context",
                "the cache was made by another model; read it with the model that made it",
            ));
        }
        let rows = positions[0].len();
        let rope = self.rope(positions);
        let mut hidden = embeds;
        for (layer, c) in self.layers.iter().zip(&cache.layers) {
            layer.read(&mut hidden, rows, &rope, c);
        }
        self.norm.forward(&mut hidden);
        Ok(hidden)
    }

    /// The LM head over final hidden states `[B, T, hidden]` -> `[B, T, vocab]`.
    pub fn logits(&self, hidden: &Tensor) -> Tensor {
        let (v, rows) = (
            self.config.vocab_size,
            hidden.numel() / self.config.hidden_size,
        );
        let mut out = vec![0.0f32; rows * v];
        linear(&hidden.data, rows, &self.lm_head, None, &mut out);
        let mut shape = hidden.shape.clone();
        *shape.last_mut().unwrap_or(&mut 0) = v;
        Tensor::new(&shape, out)
    }

    /// Runs the backbone. With `all_layers`, also returns every layer's hidden state; with
    /// `logits`, the LM head's output.
    pub fn forward(
        &self,
        input: &BackboneInput,
        all_layers: bool,
        logits: bool,
    ) -> Result<BackboneOutput, ModelError> {
        let Batch {
            batch,
            seq,
            valid,
            positions,
        } = input.validate(&self.config)?;
        let h = self.config.hidden_size;
        // 1. Embeddings [B*T, hidden].
        let mut hidden = match &input.tokens {
            Tokens::Ids(ids) => {
                self.embed(&ids.data.iter().map(|&i| i as usize).collect::<Vec<_>>())
            }
            Tokens::Embeds(e) => e.data.clone(),
        };
        // 2. RoPE tables for every token, shared by all attention layers.
        let rope = self.rope([&positions[0], &positions[1], &positions[2]]);
        let ctx = Context {
            batch,
            seq,
            valid,
            rope,
            capture: false,
        };
        let shape = [batch, seq, h];
        let mut hidden_states = Vec::new();
        if all_layers {
            hidden_states.push(Tensor::new(&shape, hidden.clone()));
        }
        // 3. The layers, then the final norm.
        for (i, layer) in self.layers.iter().enumerate() {
            layer.forward(&mut hidden, &ctx);
            if all_layers && i + 1 < self.layers.len() {
                hidden_states.push(Tensor::new(&shape, hidden.clone()));
            }
        }
        self.norm.forward(&mut hidden);
        if all_layers {
            hidden_states.push(Tensor::new(&shape, hidden.clone()));
        }
        // 4. The LM head, when asked.
        let last_hidden_state = Tensor::new(&shape, hidden);
        let logits = logits.then(|| self.logits(&last_hidden_state));
        Ok(BackboneOutput {
            last_hidden_state,
            hidden_states,
            logits,
        })
    }
}
