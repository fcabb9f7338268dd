//! The decoder stack both families share: embeddings, `L` pre-norm residual layers (each a token
//! mixer and a SwiGLU MLP), the final norm, and the (possibly tied) LM head.
//!
//! | family | mixer per layer | norms | attention |
//! |---|---|---|---|
//! | `qwen3` | full attention | `w * x_hat` | q/k norm, full RoPE |
//! | `qwen3_5` | `layer_types`: Gated DeltaNet or full attention | `(1 + w) * x_hat` | q/k norm, output gate, partial multi-section RoPE |

use std::path::Path;
use std::sync::Arc;

use crate::backend::cpu::delta_rule::DeltaLayout;
use crate::backend::cpu::embedding::embedding;
use crate::backend::cpu::matmul::{linear, Precision};
use crate::backend::cpu::rope::{frequency_rows, inv_freq, rope_tables};
use crate::backend::gpu::{self, GpuError};
use crate::backend::{Backend, Cpu};
use crate::tensor::{Checkpoint, Tensor, Weight};

use super::attention::Attention;
use super::config::config_path;
use super::context::{Context, LayerCache, Rope};
use super::gated_deltanet::GatedDeltaNet;
use super::input::Batch;
use super::mlp::Mlp;
use super::norm::RmsNorm;
use crate::model::{BackboneConfig, BackboneInput, LayerKind, ModelError, Tokens, Weights};

/// A processed context, on the backend that made it: every layer's cache. Queries read it
/// without changing it, so any number of them can be answered, now or later, from one context
/// forward.
pub struct ContextCache<B: Backend = Cpu> {
    pub(crate) layers: Vec<LayerCache<B>>,
    /// The backbone instance that made it (see `MODEL_IDS`).
    model: u64,
    /// Tokens in the context.
    pub len: usize,
}

pub(crate) enum Mixer<B: Backend> {
    Attention(Attention<B>),
    GatedDeltaNet(GatedDeltaNet<B>),
}

pub(crate) struct DecoderLayer<B: Backend = Cpu> {
    pub(crate) input_layernorm: RmsNorm<B>,
    pub(crate) mixer: Mixer<B>,
    pub(crate) post_attention_layernorm: RmsNorm<B>,
    pub(crate) mlp: Mlp<B>,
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

    fn on<B: Backend>(&self, b: &B) -> DecoderLayer<B> {
        DecoderLayer {
            input_layernorm: self.input_layernorm.on(b),
            mixer: match &self.mixer {
                Mixer::Attention(a) => Mixer::Attention(a.on(b)),
                Mixer::GatedDeltaNet(d) => Mixer::GatedDeltaNet(d.on(b)),
            },
            post_attention_layernorm: self.post_attention_layernorm.on(b),
            mlp: self.mlp.on(b),
        }
    }
}

impl<B: Backend> DecoderLayer<B> {
    /// `h = h + mixer(norm(h)); h = h + mlp(norm(h))`, in place on `[B*T, hidden]`.
    fn forward(
        &self,
        b: &B,
        h: &mut B::Tensor,
        ctx: &Context<B>,
    ) -> Result<Option<LayerCache<B>>, GpuError> {
        let mut cache = None;
        self.residual(b, h, ctx.batch * ctx.seq, |x| {
            let (y, c) = match &self.mixer {
                Mixer::Attention(a) => a.forward(b, x, ctx)?,
                Mixer::GatedDeltaNet(d) => d.forward(b, x, ctx)?,
            };
            cache = c;
            Ok(y)
        })?;
        Ok(cache)
    }

    /// The same residual block for `rows` query tokens, each reading `cache` alone.
    fn read(
        &self,
        b: &B,
        h: &mut B::Tensor,
        rows: usize,
        rope: &Rope<B>,
        cache: &LayerCache<B>,
    ) -> Result<(), GpuError> {
        self.residual(b, h, rows, |x| match (&self.mixer, cache) {
            (Mixer::Attention(a), LayerCache::Attention { k, v }) => a.read(b, x, rows, rope, k, v),
            (Mixer::GatedDeltaNet(d), LayerCache::DeltaNet { window, state }) => {
                d.read(b, x, rows, window, state)
            }
            _ => unreachable!("a cache is built by the same layer that reads it"),
        })
    }

    fn residual(
        &self,
        b: &B,
        h: &mut B::Tensor,
        rows: usize,
        mixer: impl FnOnce(&B::Tensor) -> Result<B::Tensor, GpuError>,
    ) -> Result<(), GpuError> {
        let mut x = b.duplicate(h);
        self.input_layernorm.forward(b, &mut x);
        b.add(h, &mixer(&x)?);
        let mut x = b.duplicate(h);
        self.post_attention_layernorm.forward(b, &mut x);
        b.add(h, &self.mlp.forward(b, &x, rows));
        Ok(())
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

/// A Qwen3 or Qwen3.5 text backbone, its layers on backend `B` (the CPU unless moved with
/// [`Backbone::on`]). Embeddings and the LM head stay on the host: the token table of a real
/// model is the largest tensor it has, and GLaM reads neither from the device.
pub struct Backbone<B: Backend = Cpu> {
    pub config: BackboneConfig,
    backend: Arc<B>,
    pub(crate) embed_tokens: Weight,
    pub(crate) layers: Vec<DecoderLayer<B>>,
    pub(crate) norm: RmsNorm<B>,
    pub(crate) lm_head: Weight,
    pub(crate) inv_freq: Vec<f32>,
    pub(crate) freq_rows: Vec<usize>,
    weight_bytes: usize,
    /// Tells this instance's context caches from other models'.
    id: u64,
}

/// Identities of backbone instances, so a cache is only read by the model that made it.
static MODEL_IDS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

fn next_id() -> u64 {
    MODEL_IDS.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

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
            backend: Arc::new(Cpu::default()),
            embed_tokens,
            layers,
            norm,
            lm_head,
            weight_bytes: root.used_bytes(),
            id: next_id(),
        })
    }

    /// The same model with its linear layers, the LM head included, at `precision` on the CPU
    /// (their weights packed once, here), a model of its own.
    pub fn at_precision(&self, precision: Precision) -> Self {
        let cpu = Cpu::new(precision);
        let mut model = self.on(Arc::new(cpu));
        model.lm_head = cpu.weight(&self.lm_head);
        model
    }

    /// The same model with its layers on `backend` (their weights uploaded once), a model of
    /// its own: its caches are read by it alone.
    pub fn on<B: Backend>(&self, backend: Arc<B>) -> Backbone<B> {
        Backbone {
            config: self.config.clone(),
            layers: self.layers.iter().map(|l| l.on(&*backend)).collect(),
            norm: self.norm.on(&*backend),
            backend,
            embed_tokens: self.embed_tokens.clone(),
            lm_head: self.lm_head.clone(),
            inv_freq: self.inv_freq.clone(),
            freq_rows: self.freq_rows.clone(),
            weight_bytes: self.weight_bytes,
            id: next_id(),
        }
    }
}

impl<B: Backend> Backbone<B> {
    /// The backend the layers run on.
    pub fn backend(&self) -> &B {
        &self.backend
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

    fn rope(&self, positions: [&[i64]; 3]) -> Rope<B> {
        let (cos, sin) = rope_tables(positions, &self.inv_freq, &self.freq_rows);
        Rope {
            half: self.inv_freq.len(),
            cos: self.backend.input(&cos),
            sin: self.backend.input(&sin),
        }
    }

    /// Embeddings of token ids, `[ids.len(), hidden]`. Ids must be inside the vocabulary.
    pub fn embed(&self, ids: &[usize]) -> Vec<f32> {
        let mut e = vec![0.0f32; ids.len() * self.config.hidden_size];
        embedding(&self.embed_tokens, ids, &mut e);
        e
    }

    /// Runs one context `[T, hidden]` (three position rows of T) causally and keeps, on the
    /// backend, what query reading needs.
    pub fn prefill(
        &self,
        embeds: &[f32],
        positions: [&[i64]; 3],
    ) -> Result<ContextCache<B>, ModelError> {
        self.prefill_embeds(self.backend.input(embeds), positions)
    }

    /// [`Backbone::prefill`] of embeddings already on the backend.
    pub(crate) fn prefill_embeds(
        &self,
        mut hidden: B::Tensor,
        positions: [&[i64]; 3],
    ) -> Result<ContextCache<B>, ModelError> {
        let b = &*self.backend;
        let seq = positions[0].len();
        let ctx = Context {
            batch: 1,
            seq,
            key_valid: b.flags(&vec![true; seq]),
            row_mask: None,
            rope: self.rope(positions),
            capture: true,
        };
        let mut layers = Vec::with_capacity(self.layers.len());
        for layer in &self.layers {
            layers.extend(layer.forward(b, &mut hidden, &ctx)?);
        }
        Ok(ContextCache {
            layers,
            len: seq,
            model: self.id,
        })
    }

    /// Reads `[M, hidden]` query tokens (three position rows of M), each as the single next
    /// token after the cached context, alone: queries never see one another. Returns their
    /// final-normed hidden states `[M, hidden]`.
    pub fn read(
        &self,
        cache: &ContextCache<B>,
        embeds: &[f32],
        positions: [&[i64]; 3],
    ) -> Result<Vec<f32>, ModelError> {
        let hidden = self.read_hidden(cache, embeds, positions)?;
        Ok(self.backend.download(&hidden)?)
    }

    /// [`Backbone::read`], its hidden states left on the backend.
    pub(crate) fn read_hidden(
        &self,
        cache: &ContextCache<B>,
        embeds: &[f32],
        positions: [&[i64]; 3],
    ) -> Result<B::Tensor, ModelError> {
        if cache.model != self.id {
            return Err(ModelError::input(
                "context",
                "the cache was made by another model; read it with the model that made it",
            ));
        }
        let b = &*self.backend;
        let rows = positions[0].len();
        let rope = self.rope(positions);
        let mut hidden = b.input(embeds);
        for (layer, c) in self.layers.iter().zip(&cache.layers) {
            layer.read(b, &mut hidden, rows, &rope, c)?;
        }
        self.norm.forward(b, &mut hidden);
        Ok(hidden)
    }

    /// The LM head over final hidden states `[B, T, hidden]` -> `[B, T, vocab]`, on the host.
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
        // 1. Embeddings [B*T, hidden], on the host.
        let embeds = match &input.tokens {
            Tokens::Ids(ids) => {
                self.embed(&ids.data.iter().map(|&i| i as usize).collect::<Vec<_>>())
            }
            Tokens::Embeds(e) => e.data.clone(),
        };
        // 2. Sequences are independent: a batch whose buffers would pass the device's binding
        // limit runs as several calls.
        let per = self.sequence_bytes(seq);
        let fit = match self.backend.binding_limit() {
            None => batch.max(1),
            Some(limit) if limit < per => {
                return Err(GpuError::Unsupported {
                    op: "forward",
                    reason: format!(
                        "one sequence of {seq} tokens needs a buffer of {per} bytes, over the device's storage-binding limit of {limit} bytes"
                    ),
                }
                .into())
            }
            Some(limit) => (limit / per) as usize,
        };
        let (mut last, mut layers) = (Vec::with_capacity(batch * seq * h), Vec::<Vec<f32>>::new());
        for b0 in (0..batch).step_by(fit) {
            let r = b0 * seq..(b0 + fit).min(batch) * seq;
            let (l, per_layer) = self.forward_rows(
                &embeds[r.start * h..r.end * h],
                valid.as_ref().map(|v| &v[r.clone()]),
                std::array::from_fn(|i| &positions[i][r.clone()]),
                seq,
                all_layers,
            )?;
            last.extend(l);
            layers.resize_with(per_layer.len(), Vec::new);
            layers
                .iter_mut()
                .zip(per_layer)
                .for_each(|(a, b)| a.extend(b));
        }
        // 3. The hidden states as `transformers` numbers them, and the LM head when asked.
        let shape = [batch, seq, h];
        let last_hidden_state = Tensor::new(&shape, last);
        let mut hidden_states = vec![];
        if all_layers {
            hidden_states.push(Tensor::new(&shape, embeds));
            hidden_states.extend(layers.into_iter().map(|l| Tensor::new(&shape, l)));
            hidden_states.push(last_hidden_state.clone());
        }
        let logits = logits.then(|| self.logits(&last_hidden_state));
        Ok(BackboneOutput {
            last_hidden_state,
            hidden_states,
            logits,
        })
    }

    /// The forward of whole sequences of `seq` tokens: the final-normed hidden states, and
    /// with `all_layers` the output of every layer but the last.
    fn forward_rows(
        &self,
        embeds: &[f32],
        valid: Option<&[bool]>,
        positions: [&[i64]; 3],
        seq: usize,
        all_layers: bool,
    ) -> Result<(Vec<f32>, Vec<Vec<f32>>), ModelError> {
        let b = &*self.backend;
        let h = self.config.hidden_size;
        let rows = positions[0].len();
        let row_mask = valid.map(|v| {
            b.input(
                &v.iter()
                    .flat_map(|&ok| std::iter::repeat_n(if ok { 1.0 } else { 0.0 }, h))
                    .collect::<Vec<f32>>(),
            )
        });
        let ctx = Context {
            batch: rows / seq,
            seq,
            key_valid: b.flags(valid.unwrap_or(&vec![true; rows])),
            row_mask,
            rope: self.rope(positions),
            capture: false,
        };
        let mut hidden = b.input(embeds);
        let mut layers = Vec::new();
        for (i, layer) in self.layers.iter().enumerate() {
            layer.forward(b, &mut hidden, &ctx)?;
            if all_layers && i + 1 < self.layers.len() {
                layers.push(b.download(&hidden)?);
            }
        }
        self.norm.forward(b, &mut hidden);
        Ok((b.download(&hidden)?, layers))
    }

    /// The largest buffer the forward of one sequence of `seq` tokens makes, in bytes: a row of
    /// the widest activation for each token, or the GPU delta rule's per-chunk buffers.
    fn sequence_bytes(&self, seq: usize) -> u64 {
        let c = &self.config;
        let attention = c.num_attention_heads * c.head_dim * 2;
        let mut width = c.hidden_size.max(c.intermediate_size).max(attention);
        let mut scratch = 0;
        if let Some(l) = &c.linear {
            let layout = DeltaLayout {
                nk: l.num_key_heads,
                nv: l.num_value_heads,
                dk: l.key_head_dim,
                dv: l.value_head_dim,
            };
            // The input projection: q, k, v and the output gate z.
            width = width.max(2 * layout.nk * layout.dk + 2 * layout.nv * layout.dv);
            let state = layout.nv * layout.dk * layout.dv;
            scratch = gpu::delta_rule::scratch_len(&layout, 1, seq).max(state);
        }
        (4 * (seq * width).max(scratch)) as u64
    }
}
