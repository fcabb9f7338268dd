//! The backbone on the GPU: the CPU model's weights uploaded once (as f32), and the same
//! forward as `backbone.rs`, op for op, on the kernels of `backend::gpu`. The Gated DeltaNet
//! prefill runs the recurrence token by token on the device, which computes the same function
//! as the CPU's chunked form.

use std::sync::Arc;

use crate::backend::cpu::attention::{AttentionDims, ReadDims};
use crate::backend::gpu::delta_rule::DeltaLayout;
use crate::backend::gpu::matmul::{GpuWeight, WeightStorage};
use crate::backend::gpu::norm::L2Groups;
use crate::backend::gpu::{self, Gpu, GpuBuffer, GpuError};
use crate::tensor::Tensor;

use super::attention::Attention;
use super::backbone::{DecoderLayer, Mixer};
use super::gated_deltanet::GatedDeltaNet;
use super::input::Batch;
use super::linear::Linear;
use super::mlp::Mlp;
use super::norm::RmsNorm;
use super::{Backbone, BackboneInput, BackboneOutput, ModelError, Tokens};

pub(crate) struct GpuLinear {
    w: GpuWeight,
    b: Option<GpuBuffer>,
}

impl GpuLinear {
    /// Uploads the weight as f16 where the device stores weights so ([`Gpu::f16_weights`]),
    /// else as f32 (results then match the CPU to f32 rounding).
    pub(crate) fn new(gpu: &Gpu, l: &Linear) -> Self {
        let storage = if gpu.f16_weights() {
            WeightStorage::F16
        } else {
            WeightStorage::F32
        };
        let (n, k) = (l.weight.shape[0], l.weight.shape[1]);
        Self {
            w: GpuWeight::upload(gpu, &l.weight.to_f32(), n, k, storage),
            b: l.bias.as_ref().map(|b| gpu.upload(b)),
        }
    }

    pub(crate) fn forward(&self, gpu: &Gpu, x: &GpuBuffer, rows: usize) -> GpuBuffer {
        let y = gpu.output(rows * self.w.n);
        gpu::matmul::linear(gpu, x, rows, &self.w, self.b.as_ref(), &y);
        y
    }
}

struct GpuNorm {
    w: GpuBuffer,
    eps: f32,
    offset: f32,
}

impl GpuNorm {
    fn new(gpu: &Gpu, n: &RmsNorm) -> Self {
        Self {
            w: gpu.upload(&n.weight),
            eps: n.eps,
            offset: n.offset,
        }
    }

    fn forward(&self, gpu: &Gpu, x: &GpuBuffer) {
        gpu::norm::rms_norm(gpu, x, &self.w, self.eps, self.offset);
    }
}

struct GpuMlp {
    gate: GpuLinear,
    up: GpuLinear,
    down: GpuLinear,
}

impl GpuMlp {
    fn new(gpu: &Gpu, m: &Mlp) -> Self {
        Self {
            gate: GpuLinear::new(gpu, &m.gate_proj),
            up: GpuLinear::new(gpu, &m.up_proj),
            down: GpuLinear::new(gpu, &m.down_proj),
        }
    }

    fn forward(&self, gpu: &Gpu, x: &GpuBuffer, rows: usize) -> GpuBuffer {
        let g = self.gate.forward(gpu, x, rows);
        gpu::activation::swiglu(gpu, &g, &self.up.forward(gpu, x, rows));
        self.down.forward(gpu, &g, rows)
    }
}

struct GpuAttention {
    q: GpuLinear,
    k: GpuLinear,
    v: GpuLinear,
    o: GpuLinear,
    q_norm: GpuNorm,
    k_norm: GpuNorm,
    heads: usize,
    kv_heads: usize,
    head_dim: usize,
    gated: bool,
}

impl GpuAttention {
    fn new(gpu: &Gpu, a: &Attention) -> Self {
        Self {
            q: GpuLinear::new(gpu, &a.q_proj),
            k: GpuLinear::new(gpu, &a.k_proj),
            v: GpuLinear::new(gpu, &a.v_proj),
            o: GpuLinear::new(gpu, &a.o_proj),
            q_norm: GpuNorm::new(gpu, &a.q_norm),
            k_norm: GpuNorm::new(gpu, &a.k_norm),
            heads: a.heads,
            kv_heads: a.kv_heads,
            head_dim: a.head_dim,
            gated: a.gated,
        }
    }

    /// q (and gate), k, v of `rows` tokens, with norms and RoPE applied.
    fn project(
        &self,
        gpu: &Gpu,
        x: &GpuBuffer,
        rows: usize,
        rope: &GpuRope,
    ) -> (GpuBuffer, Option<GpuBuffer>, GpuBuffer, GpuBuffer) {
        let (heads, d) = (self.heads, self.head_dim);
        let q_full = self.q.forward(gpu, x, rows);
        let (q, gate) = if self.gated {
            let (q, gate) = (gpu.output(rows * heads * d), gpu.output(rows * heads * d));
            gpu::attention::split_heads(gpu, &q_full, d, &q, &gate);
            (q, Some(gate))
        } else {
            (q_full, None)
        };
        let (k, v) = (self.k.forward(gpu, x, rows), self.v.forward(gpu, x, rows));
        self.q_norm.forward(gpu, &q);
        self.k_norm.forward(gpu, &k);
        gpu::rope::apply_rope(gpu, &q, heads, d, rope.half, &rope.cos, &rope.sin);
        gpu::rope::apply_rope(gpu, &k, self.kv_heads, d, rope.half, &rope.cos, &rope.sin);
        (q, gate, k, v)
    }

    fn finish(&self, gpu: &Gpu, out: GpuBuffer, gate: Option<GpuBuffer>, rows: usize) -> GpuBuffer {
        if let Some(gate) = gate {
            gpu::activation::sigmoid_gate(gpu, &out, &gate);
        }
        self.o.forward(gpu, &out, rows)
    }

    fn scale(&self) -> f32 {
        (self.head_dim as f64).powf(-0.5) as f32
    }

    fn forward(
        &self,
        gpu: &Gpu,
        x: &GpuBuffer,
        ctx: &GpuContext,
    ) -> Result<(GpuBuffer, Option<GpuLayerCache>), GpuError> {
        let rows = ctx.batch * ctx.seq;
        let (heads, d) = (self.heads, self.head_dim);
        let (q, gate, k, v) = self.project(gpu, x, rows, &ctx.rope);
        let out = gpu.output(rows * heads * d);
        let dims = AttentionDims {
            batch: ctx.batch,
            seq: ctx.seq,
            heads,
            kv_heads: self.kv_heads,
            head_dim: d,
        };
        gpu::attention::causal_attention(
            gpu,
            &q,
            &k,
            &v,
            &ctx.key_valid,
            dims,
            self.scale(),
            &out,
        )?;
        let cache = ctx.capture.then_some(GpuLayerCache::Attention { k, v });
        Ok((self.finish(gpu, out, gate, rows), cache))
    }

    fn read(
        &self,
        gpu: &Gpu,
        x: &GpuBuffer,
        rows: usize,
        rope: &GpuRope,
        ctx_k: &GpuBuffer,
        ctx_v: &GpuBuffer,
    ) -> Result<GpuBuffer, GpuError> {
        let (heads, d) = (self.heads, self.head_dim);
        let (q, gate, k, v) = self.project(gpu, x, rows, rope);
        let out = gpu.output(rows * heads * d);
        let dims = ReadDims {
            queries: rows,
            context: ctx_k.len / (self.kv_heads * d),
            heads,
            kv_heads: self.kv_heads,
            head_dim: d,
        };
        gpu::attention::attention_read(gpu, &q, &k, &v, ctx_k, ctx_v, dims, self.scale(), &out)?;
        Ok(self.finish(gpu, out, gate, rows))
    }
}

struct GpuDeltaNet {
    qkv: GpuLinear,
    z: GpuLinear,
    b: GpuLinear,
    a: GpuLinear,
    out: GpuLinear,
    conv_weight: GpuBuffer,
    neg_a: GpuBuffer,
    dt_bias: GpuBuffer,
    norm_weight: GpuBuffer,
    eps: f32,
    kernel: usize,
    layout: DeltaLayout,
}

impl GpuDeltaNet {
    fn new(gpu: &Gpu, d: &GatedDeltaNet) -> Self {
        let c = &d.dims;
        Self {
            qkv: GpuLinear::new(gpu, &d.in_proj_qkv),
            z: GpuLinear::new(gpu, &d.in_proj_z),
            b: GpuLinear::new(gpu, &d.in_proj_b),
            a: GpuLinear::new(gpu, &d.in_proj_a),
            out: GpuLinear::new(gpu, &d.out_proj),
            conv_weight: gpu.upload(&d.conv_weight),
            neg_a: gpu.upload(&d.neg_a),
            dt_bias: gpu.upload(&d.dt_bias),
            norm_weight: gpu.upload(&d.norm_weight),
            eps: d.eps,
            kernel: c.conv_kernel,
            layout: DeltaLayout {
                nk: c.num_key_heads,
                nv: c.num_value_heads,
                dk: c.key_head_dim,
                dv: c.value_head_dim,
            },
        }
    }

    fn conv_dim(&self) -> usize {
        let DeltaLayout { nk, nv, dk, dv } = self.layout;
        2 * nk * dk + nv * dv
    }

    /// Projections of `rows` tokens: qkv, z, and the gates beta, g.
    fn project(&self, gpu: &Gpu, x: &GpuBuffer, rows: usize) -> [GpuBuffer; 4] {
        let qkv = self.qkv.forward(gpu, x, rows);
        let z = self.z.forward(gpu, x, rows);
        let (beta, a) = (self.b.forward(gpu, x, rows), self.a.forward(gpu, x, rows));
        let g = gpu.output(rows * self.layout.nv);
        gpu::delta_rule::gates(gpu, &beta, &a, &self.dt_bias, &self.neg_a, &g);
        [qkv, z, beta, g]
    }

    /// L2 norms of q and k (q scaled by dk^-1/2) inside the conv output, in place.
    fn normalize(&self, gpu: &Gpu, mixed: &GpuBuffer, rows: usize) {
        let DeltaLayout { nk, dk, .. } = self.layout;
        let groups = L2Groups {
            rows,
            stride: self.conv_dim(),
            first: 0,
            dim: dk,
            groups: 2 * nk,
            split: nk,
            scale_a: (dk as f64).powf(-0.5) as f32,
            scale_b: 1.0,
        };
        gpu::norm::l2_norm(gpu, mixed, groups, 1e-6);
    }

    fn finish(&self, gpu: &Gpu, core: &GpuBuffer, z: &GpuBuffer, rows: usize) -> GpuBuffer {
        gpu::norm::gated_rms_norm(gpu, core, z, &self.norm_weight, self.eps);
        self.out.forward(gpu, core, rows)
    }

    fn forward(
        &self,
        gpu: &Gpu,
        x: &GpuBuffer,
        ctx: &GpuContext,
    ) -> Result<(GpuBuffer, Option<GpuLayerCache>), GpuError> {
        let rows = ctx.batch * ctx.seq;
        let DeltaLayout { nv, dk, dv, .. } = self.layout;
        let conv_dim = self.conv_dim();
        // 1. Padded tokens are zeroed; 2. projections, gates, the causal conv, q/k L2 norms.
        if let Some(mask) = &ctx.row_mask {
            gpu::activation::mul(gpu, x, mask);
        }
        let [qkv, z, beta, g] = self.project(gpu, x, rows);
        let mixed = gpu.output(rows * conv_dim);
        gpu::conv::causal_conv1d_silu(
            gpu,
            &qkv,
            ctx.seq,
            conv_dim,
            &self.conv_weight,
            self.kernel,
            &mixed,
        );
        self.normalize(gpu, &mixed, rows);
        // 3. The delta rule per (sequence, head); 4. gated norm and output projection.
        let (state, core) = (
            gpu.output(ctx.batch * nv * dk * dv),
            gpu.output(rows * nv * dv),
        );
        gpu::delta_rule::prefill(
            gpu,
            &mixed,
            &g,
            &beta,
            self.layout,
            ctx.batch,
            ctx.seq,
            &state,
            &core,
        )?;
        // What a query read continues from: the state and the last K - 1 conv inputs.
        let cache = ctx.capture.then(|| {
            let keep = (self.kernel - 1).min(ctx.seq);
            let window = gpu.zeros((self.kernel - 1) * conv_dim);
            gpu.copy_into(
                &qkv,
                (ctx.seq - keep) * conv_dim,
                &window,
                (self.kernel - 1 - keep) * conv_dim,
                keep * conv_dim,
            );
            GpuLayerCache::DeltaNet { window, state }
        });
        Ok((self.finish(gpu, &core, &z, rows), cache))
    }

    fn read(
        &self,
        gpu: &Gpu,
        x: &GpuBuffer,
        rows: usize,
        window: &GpuBuffer,
        state: &GpuBuffer,
    ) -> Result<GpuBuffer, GpuError> {
        let DeltaLayout { nv, dv, .. } = self.layout;
        let [qkv, z, beta, g] = self.project(gpu, x, rows);
        let mixed = gpu.output(rows * self.conv_dim());
        gpu::conv::causal_conv1d_silu_read(
            gpu,
            window,
            &qkv,
            self.conv_dim(),
            &self.conv_weight,
            self.kernel,
            &mixed,
        );
        self.normalize(gpu, &mixed, rows);
        let core = gpu.output(rows * nv * dv);
        gpu::delta_rule::read(gpu, &mixed, &g, &beta, self.layout, rows, state, &core)?;
        Ok(self.finish(gpu, &core, &z, rows))
    }
}

enum GpuMixer {
    Attention(Box<GpuAttention>),
    DeltaNet(Box<GpuDeltaNet>),
}

struct GpuLayer {
    input_norm: GpuNorm,
    mixer: GpuMixer,
    post_norm: GpuNorm,
    mlp: GpuMlp,
}

/// RoPE tables of the tokens of one call, on the device.
struct GpuRope {
    half: usize,
    cos: GpuBuffer,
    sin: GpuBuffer,
}

/// Per-call device state: sizes, the RoPE tables, key validity, the padding mask of rows, and
/// whether to keep what a query read needs.
struct GpuContext {
    batch: usize,
    seq: usize,
    rope: GpuRope,
    key_valid: GpuBuffer,
    row_mask: Option<GpuBuffer>,
    capture: bool,
}

/// What one layer keeps of a context, on the device (see `LayerCache`).
enum GpuLayerCache {
    Attention { k: GpuBuffer, v: GpuBuffer },
    DeltaNet { window: GpuBuffer, state: GpuBuffer },
}

/// A processed context on the device; query reads leave it unchanged.
pub struct GpuContextCache {
    layers: Vec<GpuLayerCache>,
    model: u64,
    /// Tokens in the context.
    pub len: usize,
}

impl GpuLayer {
    fn residual(
        &self,
        gpu: &Gpu,
        hidden: &GpuBuffer,
        rows: usize,
        mixer: impl FnOnce(&GpuBuffer) -> Result<GpuBuffer, GpuError>,
    ) -> Result<(), GpuError> {
        let x = gpu.copy(hidden);
        self.input_norm.forward(gpu, &x);
        gpu::activation::add(gpu, hidden, &mixer(&x)?);
        let x = gpu.copy(hidden);
        self.post_norm.forward(gpu, &x);
        gpu::activation::add(gpu, hidden, &self.mlp.forward(gpu, &x, rows));
        Ok(())
    }

    fn forward(
        &self,
        gpu: &Gpu,
        hidden: &GpuBuffer,
        ctx: &GpuContext,
    ) -> Result<Option<GpuLayerCache>, GpuError> {
        let mut cache = None;
        self.residual(gpu, hidden, ctx.batch * ctx.seq, |x| {
            let (y, c) = match &self.mixer {
                GpuMixer::Attention(a) => a.forward(gpu, x, ctx)?,
                GpuMixer::DeltaNet(d) => d.forward(gpu, x, ctx)?,
            };
            cache = c;
            Ok(y)
        })?;
        Ok(cache)
    }

    fn read(
        &self,
        gpu: &Gpu,
        hidden: &GpuBuffer,
        rows: usize,
        rope: &GpuRope,
        cache: &GpuLayerCache,
    ) -> Result<(), GpuError> {
        self.residual(gpu, hidden, rows, |x| match (&self.mixer, cache) {
            (GpuMixer::Attention(a), GpuLayerCache::Attention { k, v }) => {
                a.read(gpu, x, rows, rope, k, v)
            }
            (GpuMixer::DeltaNet(d), GpuLayerCache::DeltaNet { window, state }) => {
                d.read(gpu, x, rows, window, state)
            }
            _ => unreachable!("a cache is built by the same layer that reads it"),
        })
    }
}

/// A backbone whose weights live on a GPU.
pub struct GpuBackbone {
    gpu: Arc<Gpu>,
    cpu: Arc<Backbone>,
    layers: Vec<GpuLayer>,
    norm: GpuNorm,
    id: u64,
}

impl GpuBackbone {
    /// Uploads the weights of `cpu` (widened to f32) to `gpu`. The CPU model stays the source
    /// of embeddings and RoPE tables.
    pub fn new(gpu: Arc<Gpu>, cpu: Arc<Backbone>) -> Self {
        let g = &gpu;
        let layers = cpu
            .layers
            .iter()
            .map(|l: &DecoderLayer| GpuLayer {
                input_norm: GpuNorm::new(g, &l.input_layernorm),
                mixer: match &l.mixer {
                    Mixer::Attention(a) => GpuMixer::Attention(Box::new(GpuAttention::new(g, a))),
                    Mixer::GatedDeltaNet(d) => GpuMixer::DeltaNet(Box::new(GpuDeltaNet::new(g, d))),
                },
                post_norm: GpuNorm::new(g, &l.post_attention_layernorm),
                mlp: GpuMlp::new(g, &l.mlp),
            })
            .collect();
        let norm = GpuNorm::new(g, &cpu.norm);
        Self {
            gpu,
            cpu,
            layers,
            norm,
            id: super::backbone::MODEL_IDS.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
        }
    }

    pub fn gpu(&self) -> &Gpu {
        &self.gpu
    }

    fn rope(&self, positions: [&[i64]; 3]) -> GpuRope {
        let r = self.cpu.rope(positions);
        GpuRope {
            half: r.half,
            cos: self.gpu.input(&r.cos),
            sin: self.gpu.input(&r.sin),
        }
    }

    /// As [`Backbone::prefill`]: one context `[T, hidden]` run causally, its cache kept on the
    /// device.
    pub fn prefill(
        &self,
        embeds: &[f32],
        positions: [&[i64]; 3],
    ) -> Result<GpuContextCache, ModelError> {
        let gpu = &*self.gpu;
        let seq = positions[0].len();
        let ctx = GpuContext {
            batch: 1,
            seq,
            rope: self.rope(positions),
            key_valid: gpu.input_u32(&vec![1; seq]),
            row_mask: None,
            capture: true,
        };
        let hidden = gpu.input(embeds);
        let mut layers = Vec::with_capacity(self.layers.len());
        for layer in &self.layers {
            layers.extend(layer.forward(gpu, &hidden, &ctx)?);
        }
        Ok(GpuContextCache {
            layers,
            len: seq,
            model: self.id,
        })
    }

    /// As [`Backbone::read`]: `[M, hidden]` query tokens, each reading the cached context alone;
    /// returns their final-normed hidden states.
    pub fn read(
        &self,
        cache: &GpuContextCache,
        embeds: &[f32],
        positions: [&[i64]; 3],
    ) -> Result<Vec<f32>, ModelError> {
        let hidden = self.read_on_device(cache, embeds, positions)?;
        Ok(self.gpu.download(&hidden)?)
    }

    /// [`GpuBackbone::read`], leaving the hidden states on the device.
    pub(crate) fn read_on_device(
        &self,
        cache: &GpuContextCache,
        embeds: &[f32],
        positions: [&[i64]; 3],
    ) -> Result<GpuBuffer, ModelError> {
        if cache.model != self.id {
            return Err(ModelError::input(
                "context",
                "the cache was made by another model; read it with the model that made it",
            ));
        }
        let gpu = &*self.gpu;
        let rows = positions[0].len();
        let rope = self.rope(positions);
        let hidden = gpu.input(embeds);
        for (layer, c) in self.layers.iter().zip(&cache.layers) {
            layer.read(gpu, &hidden, rows, &rope, c)?;
        }
        self.norm.forward(gpu, &hidden);
        Ok(hidden)
    }

    /// The same outputs as [`Backbone::forward`] (without logits), computed on the GPU.
    pub fn forward(
        &self,
        input: &BackboneInput,
        all_layers: bool,
    ) -> Result<BackboneOutput, ModelError> {
        let gpu = &*self.gpu;
        let cfg = &self.cpu.config;
        let Batch {
            batch,
            seq,
            valid,
            positions,
        } = input.validate(cfg)?;
        let (h, rows) = (cfg.hidden_size, batch * seq);
        let embeds = match &input.tokens {
            Tokens::Ids(ids) => self
                .cpu
                .embed(&ids.data.iter().map(|&i| i as usize).collect::<Vec<_>>()),
            Tokens::Embeds(e) => e.data.clone(),
        };
        let per = self.sequence_bytes(seq);
        let fit = (gpu.max_binding() / per) as usize;
        if fit == 0 {
            return Err(GpuError::Unsupported {
                op: "forward",
                reason: format!(
                    "one sequence of {seq} tokens needs a buffer of {per} bytes, over the device's storage-binding limit of {} bytes",
                    gpu.max_binding()
                ),
            }
            .into());
        }
        // Sequences are independent: a batch whose buffers would pass the binding limit runs
        // as several sub-batches.
        let (mut last, mut layers) = (Vec::with_capacity(rows * h), Vec::<Vec<f32>>::new());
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
        let shape = [batch, seq, h];
        let last = Tensor::new(&shape, last);
        let mut hidden_states = vec![];
        if all_layers {
            hidden_states.push(Tensor::new(&shape, embeds));
            hidden_states.extend(layers.into_iter().map(|l| Tensor::new(&shape, l)));
            hidden_states.push(last.clone());
        }
        Ok(BackboneOutput {
            last_hidden_state: last,
            hidden_states,
            logits: None,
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
        let gpu = &*self.gpu;
        let h = self.cpu.config.hidden_size;
        let rows = positions[0].len();
        let key_valid: Vec<u32> = match valid {
            Some(v) => v.iter().map(|&b| u32::from(b)).collect(),
            None => vec![1; rows],
        };
        let row_mask = valid.map(|v| {
            gpu.input(
                &v.iter()
                    .flat_map(|&b| std::iter::repeat_n(if b { 1.0 } else { 0.0 }, h))
                    .collect::<Vec<f32>>(),
            )
        });
        let ctx = GpuContext {
            batch: rows / seq,
            seq,
            rope: self.rope(positions),
            key_valid: gpu.input_u32(&key_valid),
            row_mask,
            capture: false,
        };
        let hidden = gpu.input(embeds);
        let mut layers = Vec::new();
        for (i, layer) in self.layers.iter().enumerate() {
            layer.forward(gpu, &hidden, &ctx)?;
            if all_layers && i + 1 < self.layers.len() {
                layers.push(gpu.download(&hidden)?);
            }
        }
        self.norm.forward(gpu, &hidden);
        Ok((gpu.download(&hidden)?, layers))
    }

    /// The largest buffer the forward of one sequence of `seq` tokens makes, in bytes: a row of
    /// the widest activation for each token, or the delta rule's per-chunk buffers.
    fn sequence_bytes(&self, seq: usize) -> u64 {
        let c = &self.cpu.config;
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
