//! The Gated DeltaNet mixer of Qwen3.5's linear-attention layers:
//! `in_proj_qkv -> causal conv1d + SiLU -> L2-normed q, k -> gated delta rule -> w * norm(o) * silu(z) -> out_proj`,
//! with `beta = sigmoid(b)` and `g = -exp(A_log) * softplus(a + dt_bias)`.

use crate::backend::cpu::delta_rule::DeltaLayout;
use crate::backend::cpu::norm::L2Groups;
use crate::backend::gpu::GpuError;
use crate::backend::{Backend, Cpu};

use super::context::{Context, LayerCache};
use crate::model::linear::Linear;
use crate::model::{BackboneConfig, LinearAttentionConfig, ModelError, Weights};

/// The epsilon of the L2 normalisation of q and k (the value of the FLA kernels).
const L2_EPS: f32 = 1e-6;

pub struct GatedDeltaNet<B: Backend = Cpu> {
    pub(crate) in_proj_qkv: Linear<B>,
    pub(crate) in_proj_z: Linear<B>,
    pub(crate) in_proj_b: Linear<B>,
    pub(crate) in_proj_a: Linear<B>,
    pub(crate) out_proj: Linear<B>,
    /// `[conv_dim, kernel]`.
    pub(crate) conv_weight: B::Tensor,
    /// `-exp(A_log)` per value head.
    pub(crate) neg_a: B::Tensor,
    pub(crate) dt_bias: B::Tensor,
    pub(crate) norm_weight: B::Tensor,
    pub(crate) eps: f32,
    pub(crate) dims: LinearAttentionConfig,
}

impl GatedDeltaNet {
    pub fn new(
        cfg: &BackboneConfig,
        lin: &LinearAttentionConfig,
        w: &Weights,
    ) -> Result<Self, ModelError> {
        let h = cfg.hidden_size;
        let key_dim = lin.num_key_heads * lin.key_head_dim;
        let value_dim = lin.num_value_heads * lin.value_head_dim;
        let conv_dim = 2 * key_dim + value_dim;
        let nv = lin.num_value_heads;
        Ok(Self {
            in_proj_qkv: Linear::new(&w.pp("in_proj_qkv"), conv_dim, h, false)?,
            in_proj_z: Linear::new(&w.pp("in_proj_z"), value_dim, h, false)?,
            in_proj_b: Linear::new(&w.pp("in_proj_b"), nv, h, false)?,
            in_proj_a: Linear::new(&w.pp("in_proj_a"), nv, h, false)?,
            out_proj: Linear::new(&w.pp("out_proj"), h, value_dim, false)?,
            conv_weight: w
                .pp("conv1d")
                .get_f32("weight", &[conv_dim, 1, lin.conv_kernel])?,
            neg_a: w
                .get_f32("A_log", &[nv])?
                .iter()
                .map(|a| -a.exp())
                .collect(),
            dt_bias: w.get_f32("dt_bias", &[nv])?,
            norm_weight: w.pp("norm").get_f32("weight", &[lin.value_head_dim])?,
            eps: cfg.rms_norm_eps as f32,
            dims: lin.clone(),
        })
    }

    pub(crate) fn on<B: Backend>(&self, b: &B) -> GatedDeltaNet<B> {
        GatedDeltaNet {
            in_proj_qkv: self.in_proj_qkv.on(b),
            in_proj_z: self.in_proj_z.on(b),
            in_proj_b: self.in_proj_b.on(b),
            in_proj_a: self.in_proj_a.on(b),
            out_proj: self.out_proj.on(b),
            conv_weight: b.upload(&self.conv_weight),
            neg_a: b.upload(&self.neg_a),
            dt_bias: b.upload(&self.dt_bias),
            norm_weight: b.upload(&self.norm_weight),
            eps: self.eps,
            dims: self.dims.clone(),
        }
    }
}

impl<B: Backend> GatedDeltaNet<B> {
    fn layout(&self) -> DeltaLayout {
        let d = &self.dims;
        DeltaLayout {
            nk: d.num_key_heads,
            nv: d.num_value_heads,
            dk: d.key_head_dim,
            dv: d.value_head_dim,
        }
    }

    fn conv_dim(&self) -> usize {
        let DeltaLayout { nk, nv, dk, dv } = self.layout();
        2 * nk * dk + nv * dv
    }

    /// Projections of `rows` tokens: qkv, z, and the gates beta, g.
    fn project(&self, b: &B, x: &B::Tensor, rows: usize) -> [B::Tensor; 4] {
        let qkv = self.in_proj_qkv.forward(b, x, rows);
        let z = self.in_proj_z.forward(b, x, rows);
        let mut beta = self.in_proj_b.forward(b, x, rows);
        let a = self.in_proj_a.forward(b, x, rows);
        let g = b.delta_gates(&mut beta, &a, &self.dt_bias, &self.neg_a);
        [qkv, z, beta, g]
    }

    /// L2 norms of the q and k heads (q scaled by dk^-1/2) inside the conv output, in place.
    fn normalize(&self, b: &B, mixed: &mut B::Tensor, rows: usize) {
        let DeltaLayout { nk, dk, .. } = self.layout();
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
        b.l2_norm(mixed, groups, L2_EPS);
    }

    /// Gated RMSNorm of the per-head outputs `[rows, nv, dv]`, then out_proj.
    fn finish(&self, b: &B, mut core: B::Tensor, z: &B::Tensor, rows: usize) -> B::Tensor {
        b.gated_rms_norm(&mut core, z, &self.norm_weight, self.eps);
        self.out_proj.forward(b, &core, rows)
    }

    /// `x: [B*T, hidden] -> [B*T, hidden]`; with `ctx.capture` (one sequence), also the final
    /// state of every head and the last `K - 1` conv inputs, which a later query read continues.
    pub(crate) fn forward(
        &self,
        b: &B,
        x: &B::Tensor,
        ctx: &Context<B>,
    ) -> Result<(B::Tensor, Option<LayerCache<B>>), GpuError> {
        let (seq, rows, kernel) = (ctx.seq, ctx.batch * ctx.seq, self.dims.conv_kernel);
        let conv_dim = self.conv_dim();
        // 1. Padded tokens are zeroed so they leave the conv window and the state untouched.
        let masked;
        let x = match &ctx.row_mask {
            Some(mask) => {
                let mut m = b.duplicate(x);
                b.zero_masked(&mut m, mask);
                masked = m;
                &masked
            }
            None => x,
        };
        // 2. Projections, gates, the causal conv over each sequence, the q/k L2 norms.
        let [qkv, z, beta, g] = self.project(b, x, rows);
        let mut mixed = b.causal_conv1d_silu(&qkv, seq, conv_dim, &self.conv_weight, kernel);
        self.normalize(b, &mut mixed, rows);
        // 3. The delta rule per (sequence, value head).
        let (state, core) = b.delta_prefill(&mixed, &g, &beta, self.layout(), ctx.batch, seq)?;
        // 4. What a query read needs: the final states and the conv window (zeros before the
        // start).
        let cache = ctx.capture.then(|| {
            let keep = (kernel - 1).min(seq);
            let mut window = b.zeros((kernel - 1) * conv_dim);
            b.copy_into(
                &qkv,
                (seq - keep) * conv_dim,
                &mut window,
                (kernel - 1 - keep) * conv_dim,
                keep * conv_dim,
            );
            LayerCache::DeltaNet { window, state }
        });
        // 5. Gated RMSNorm per head, then the output projection.
        Ok((self.finish(b, core, &z, rows), cache))
    }

    /// Query read: each of the `rows` tokens of `x` takes one conv step after the cached window
    /// and one delta-rule step from the cached state, alone; the cache is not changed.
    pub(crate) fn read(
        &self,
        b: &B,
        x: &B::Tensor,
        rows: usize,
        window: &B::Tensor,
        state: &B::Tensor,
    ) -> Result<B::Tensor, GpuError> {
        let [qkv, z, beta, g] = self.project(b, x, rows);
        let conv_dim = self.conv_dim();
        let mut mixed = b.causal_conv1d_silu_read(
            window,
            &qkv,
            conv_dim,
            &self.conv_weight,
            self.dims.conv_kernel,
        );
        self.normalize(b, &mut mixed, rows);
        let core = b.delta_read(&mixed, &g, &beta, self.layout(), rows, state)?;
        Ok(self.finish(b, core, &z, rows))
    }
}
