//! The Gated DeltaNet mixer of Qwen3.5's linear-attention layers:
//! `in_proj_qkv -> causal conv1d + SiLU -> L2-normed q, k -> gated delta rule -> w * norm(o) * silu(z) -> out_proj`,
//! with `beta = sigmoid(b)` and `g = -exp(A_log) * softplus(a + dt_bias)`.

use rayon::prelude::*;

use crate::backend::cpu::activation::{sigmoid, softplus};
use crate::backend::cpu::conv::causal_conv1d_silu;
use crate::backend::cpu::delta_rule::{chunked, HeadDims, HeadInputs};
use crate::backend::cpu::norm::{gated_rms_norm, l2_norm};

use super::backbone::Context;
use super::linear::Linear;
use super::{BackboneConfig, LinearAttentionConfig, ModelError, Weights};

/// The epsilon of the L2 normalisation of q and k (the value of the FLA kernels).
const L2_EPS: f32 = 1e-6;

pub struct GatedDeltaNet {
    in_proj_qkv: Linear,
    in_proj_z: Linear,
    in_proj_b: Linear,
    in_proj_a: Linear,
    out_proj: Linear,
    /// `[conv_dim, kernel]`.
    conv_weight: Vec<f32>,
    /// `-exp(A_log)` per value head.
    neg_a: Vec<f32>,
    dt_bias: Vec<f32>,
    norm_weight: Vec<f32>,
    eps: f32,
    dims: LinearAttentionConfig,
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

    /// `x: [B*T, hidden] -> [B*T, hidden]`.
    pub fn forward(&self, x: &[f32], ctx: &Context) -> Vec<f32> {
        let LinearAttentionConfig {
            conv_kernel,
            key_head_dim: dk,
            value_head_dim: dv,
            num_key_heads: nk,
            num_value_heads: nv,
        } = self.dims;
        let (batch, seq) = (ctx.batch, ctx.seq);
        let rows = batch * seq;
        let hidden = x.len() / rows;
        let (key_dim, value_dim) = (nk * dk, nv * dv);
        let conv_dim = 2 * key_dim + value_dim;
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
        let b = self.in_proj_b.forward(x, rows);
        let a = self.in_proj_a.forward(x, rows);
        let mut mixed = vec![0.0f32; rows * conv_dim];
        for (seq_in, seq_out) in qkv
            .chunks_exact(seq * conv_dim)
            .zip(mixed.chunks_exact_mut(seq * conv_dim))
        {
            causal_conv1d_silu(seq_in, conv_dim, &self.conv_weight, conv_kernel, seq_out);
        }
        // 3. Gates per token and value head: beta = sigmoid(b), g = -exp(A_log) softplus(a + dt_bias).
        let beta: Vec<f32> = b.iter().map(|&x| sigmoid(x)).collect();
        let g: Vec<f32> = a
            .chunks_exact(nv)
            .flat_map(|row| {
                row.iter()
                    .zip(&self.dt_bias)
                    .zip(&self.neg_a)
                    .map(|((&a, &dt), &na)| na * softplus(a + dt))
            })
            .collect();
        // 4. The delta rule per (sequence, value head) on that head's columns of the conv output:
        //    q, k (L2-normed, q scaled by dk^-1/2) of key head h / (nv / nk), v of head h.
        let group = nv / nk;
        let q_scale = (dk as f64).powf(-0.5) as f32;
        let heads: Vec<Vec<f32>> = (0..batch * nv)
            .into_par_iter()
            .map(|task| {
                let (bi, h) = (task / nv, task % nv);
                let seq_mixed = &mixed[bi * seq * conv_dim..(bi + 1) * seq * conv_dim];
                let kh = h / group;
                let mut qh = gather_columns(seq_mixed, conv_dim, kh * dk, dk);
                let mut khd = gather_columns(seq_mixed, conv_dim, key_dim + kh * dk, dk);
                let vh = gather_columns(seq_mixed, conv_dim, 2 * key_dim + h * dv, dv);
                l2_norm(&mut qh, dk, L2_EPS, q_scale);
                l2_norm(&mut khd, dk, L2_EPS, 1.0);
                let gh = gather_columns(&g[bi * seq * nv..(bi + 1) * seq * nv], nv, h, 1);
                let bh = gather_columns(&beta[bi * seq * nv..(bi + 1) * seq * nv], nv, h, 1);
                let inputs = HeadInputs {
                    q: &qh,
                    k: &khd,
                    v: &vh,
                    g: &gh,
                    beta: &bh,
                };
                let mut state = vec![0.0f32; dk * dv];
                let mut out = vec![0.0f32; seq * dv];
                chunked(&inputs, HeadDims { seq, dk, dv }, &mut state, &mut out);
                out
            })
            .collect();
        let mut core = vec![0.0f32; rows * value_dim];
        for (task, out) in heads.iter().enumerate() {
            let (bi, h) = (task / nv, task % nv);
            for (t, row) in out.chunks_exact(dv).enumerate() {
                let off = ((bi * seq + t) * nv + h) * dv;
                core[off..off + dv].copy_from_slice(row);
            }
        }
        // 5. Gated RMSNorm per head, then the output projection.
        gated_rms_norm(&mut core, &z, &self.norm_weight, self.eps);
        self.out_proj.forward(&core, rows)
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
