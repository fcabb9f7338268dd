//! The Gated DeltaNet mixer of Qwen3.5's linear-attention layers:
//! `in_proj_qkv -> causal conv1d + SiLU -> L2-normed q, k -> gated delta rule -> w * norm(o) * silu(z) -> out_proj`,
//! with `beta = sigmoid(b)` and `g = -exp(A_log) * softplus(a + dt_bias)`.

use rayon::prelude::*;

use crate::backend::cpu::activation::{sigmoid, softplus};
use crate::backend::cpu::conv::{causal_conv1d_silu, causal_conv1d_silu_read};
use crate::backend::cpu::delta_rule::{chunked, read, HeadDims, HeadInputs};
use crate::backend::cpu::norm::{gated_rms_norm, l2_norm};

use super::backbone::{Context, LayerCache};
use super::linear::Linear;
use super::{BackboneConfig, LinearAttentionConfig, ModelError, Weights};

/// The epsilon of the L2 normalisation of q and k (the value of the FLA kernels).
const L2_EPS: f32 = 1e-6;

pub struct GatedDeltaNet {
    pub(crate) in_proj_qkv: Linear,
    pub(crate) in_proj_z: Linear,
    pub(crate) in_proj_b: Linear,
    pub(crate) in_proj_a: Linear,
    pub(crate) out_proj: Linear,
    /// `[conv_dim, kernel]`.
    pub(crate) conv_weight: Vec<f32>,
    /// `-exp(A_log)` per value head.
    pub(crate) neg_a: Vec<f32>,
    pub(crate) dt_bias: Vec<f32>,
    pub(crate) norm_weight: Vec<f32>,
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

    fn conv_dim(&self) -> usize {
        let d = &self.dims;
        2 * d.num_key_heads * d.key_head_dim + d.num_value_heads * d.value_head_dim
    }

    /// Per token and value head: `beta = sigmoid(b)`, `g = -exp(A_log) softplus(a + dt_bias)`.
    fn gates(&self, b: &[f32], a: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let nv = self.dims.num_value_heads;
        let beta = b.iter().map(|&x| sigmoid(x)).collect();
        let g = a
            .chunks_exact(nv)
            .flat_map(|row| {
                row.iter()
                    .zip(&self.dt_bias)
                    .zip(&self.neg_a)
                    .map(|((&a, &dt), &na)| na * softplus(a + dt))
            })
            .collect();
        (beta, g)
    }

    /// Value head `h`'s inputs to the delta rule from the conv output `mixed [T, conv_dim]` and
    /// the gates `[T, nv]` of one sequence: q, k (L2-normed, q scaled by dk^-1/2) of key head
    /// `h / (nv / nk)`, v, g and beta of head `h`.
    fn head(&self, mixed: &[f32], g: &[f32], beta: &[f32], h: usize) -> [Vec<f32>; 5] {
        let LinearAttentionConfig {
            key_head_dim: dk,
            value_head_dim: dv,
            num_key_heads: nk,
            num_value_heads: nv,
            ..
        } = self.dims;
        let (conv_dim, key_dim) = (self.conv_dim(), nk * dk);
        let kh = h / (nv / nk);
        let mut q = gather_columns(mixed, conv_dim, kh * dk, dk);
        let mut k = gather_columns(mixed, conv_dim, key_dim + kh * dk, dk);
        l2_norm(&mut q, dk, L2_EPS, (dk as f64).powf(-0.5) as f32);
        l2_norm(&mut k, dk, L2_EPS, 1.0);
        let v = gather_columns(mixed, conv_dim, 2 * key_dim + h * dv, dv);
        [
            q,
            k,
            v,
            gather_columns(g, nv, h, 1),
            gather_columns(beta, nv, h, 1),
        ]
    }

    /// Gated RMSNorm of the per-head outputs `heads[b * nv + h] = [T, dv]`, then out_proj.
    fn finish(&self, heads: Vec<Vec<f32>>, z: &[f32], seq: usize) -> Vec<f32> {
        let (nv, dv) = (self.dims.num_value_heads, self.dims.value_head_dim);
        let rows = heads.len() / nv * seq;
        let mut core = vec![0.0f32; rows * nv * dv];
        for (task, out) in heads.iter().enumerate() {
            let (bi, h) = (task / nv, task % nv);
            for (t, row) in out.chunks_exact(dv).enumerate() {
                let off = ((bi * seq + t) * nv + h) * dv;
                core[off..off + dv].copy_from_slice(row);
            }
        }
        gated_rms_norm(&mut core, z, &self.norm_weight, self.eps);
        self.out_proj.forward(&core, rows)
    }

    /// `x: [B*T, hidden] -> [B*T, hidden]`; with `ctx.capture` (one sequence), also the final
    /// state of every head and the last `K - 1` conv inputs, which a later query read continues.
    pub fn forward(&self, x: &[f32], ctx: &Context) -> (Vec<f32>, Option<LayerCache>) {
        let LinearAttentionConfig {
            conv_kernel,
            key_head_dim: dk,
            value_head_dim: dv,
            num_value_heads: nv,
            ..
        } = self.dims;
        let (batch, seq) = (ctx.batch, ctx.seq);
        let rows = batch * seq;
        let hidden = x.len() / rows;
        let conv_dim = self.conv_dim();
        // 1. Padded tokens are zeroed so they leave the conv window and the state untouched.
        let masked;
        let x = match &ctx.valid {
            Some(valid) => {
                let mut m = x.to_vec();
                for (row, &ok) in m.chunks_exact_mut(hidden).zip(valid) {
                    if !ok {
                        row.fill(0.0);
                    }
                }
                masked = m;
                &masked[..]
            }
            None => x,
        };
        // 2. Projections and the causal conv over each sequence.
        let qkv = self.in_proj_qkv.forward(x, rows);
        let z = self.in_proj_z.forward(x, rows);
        let (beta, g) = self.gates(
            &self.in_proj_b.forward(x, rows),
            &self.in_proj_a.forward(x, rows),
        );
        let mut mixed = vec![0.0f32; rows * conv_dim];
        for (seq_in, seq_out) in qkv
            .chunks_exact(seq * conv_dim)
            .zip(mixed.chunks_exact_mut(seq * conv_dim))
        {
            causal_conv1d_silu(seq_in, conv_dim, &self.conv_weight, conv_kernel, seq_out);
        }
        // 3. The chunked delta rule per (sequence, value head).
        fn per_seq(v: &[f32], bi: usize, seq: usize, width: usize) -> &[f32] {
            &v[bi * seq * width..(bi + 1) * seq * width]
        }
        let results: Vec<(Vec<f32>, Vec<f32>)> = (0..batch * nv)
            .into_par_iter()
            .map(|task| {
                let (bi, h) = (task / nv, task % nv);
                let [q, k, v, gh, bh] = self.head(
                    per_seq(&mixed, bi, seq, conv_dim),
                    per_seq(&g, bi, seq, nv),
                    per_seq(&beta, bi, seq, nv),
                    h,
                );
                let inputs = HeadInputs {
                    q: &q,
                    k: &k,
                    v: &v,
                    g: &gh,
                    beta: &bh,
                };
                let mut state = vec![0.0f32; dk * dv];
                let mut out = vec![0.0f32; seq * dv];
                chunked(&inputs, HeadDims { seq, dk, dv }, &mut state, &mut out);
                (out, state)
            })
            .collect();
        let (heads, states): (Vec<_>, Vec<_>) = results.into_iter().unzip();
        // 4. What a query read needs: the final states and the conv window (zeros before the start).
        let cache = ctx.capture.then(|| {
            let keep = (conv_kernel - 1).min(seq);
            let mut window = vec![0.0f32; (conv_kernel - 1) * conv_dim];
            let skip = conv_kernel - 1 - keep;
            window[skip * conv_dim..]
                .copy_from_slice(&qkv[(seq - keep) * conv_dim..seq * conv_dim]);
            LayerCache::DeltaNet {
                window,
                state: states.concat(),
            }
        });
        // 5. Gated RMSNorm per head, then the output projection.
        (self.finish(heads, &z, seq), cache)
    }

    /// Query read: each of the `rows` tokens of `x` takes one conv step after the cached window
    /// and one delta-rule step from the cached state, alone; the cache is not changed.
    pub fn read(&self, x: &[f32], rows: usize, window: &[f32], state: &[f32]) -> Vec<f32> {
        let LinearAttentionConfig {
            conv_kernel,
            key_head_dim: dk,
            value_head_dim: dv,
            num_value_heads: nv,
            ..
        } = self.dims;
        let qkv = self.in_proj_qkv.forward(x, rows);
        let z = self.in_proj_z.forward(x, rows);
        let (beta, g) = self.gates(
            &self.in_proj_b.forward(x, rows),
            &self.in_proj_a.forward(x, rows),
        );
        let mixed = causal_conv1d_silu_read(
            window,
            &qkv,
            self.conv_dim(),
            &self.conv_weight,
            conv_kernel,
        );
        let heads: Vec<Vec<f32>> = (0..nv)
            .into_par_iter()
            .map(|h| {
                let [q, k, v, gh, bh] = self.head(&mixed, &g, &beta, h);
                let inputs = HeadInputs {
                    q: &q,
                    k: &k,
                    v: &v,
                    g: &gh,
                    beta: &bh,
                };
                let mut out = vec![0.0f32; rows * dv];
                read(
                    &inputs,
                    HeadDims { seq: rows, dk, dv },
                    &state[h * dk * dv..(h + 1) * dk * dv],
                    &mut out,
                );
                out
            })
            .collect();
        self.finish(heads, &z, rows)
    }
}

/// Columns `offset .. offset + width` of every row of a row-major matrix with `cols` columns.
fn gather_columns(src: &[f32], cols: usize, offset: usize, width: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(src.len() / cols * width);
    for row in src.chunks_exact(cols) {
        out.extend_from_slice(&row[offset..offset + width]);
    }
    out
}
