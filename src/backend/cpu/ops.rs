//! The CPU as a [`Backend`]: tensors are `Vec<f32>`, weights the checkpoint's own (any dtype,
//! widened inside the GEMM; packed for bf16 products at [`Precision::Bf16`]), and each op is
//! its reference kernel in this folder.

use rayon::prelude::*;

use super::attention::{attention, attention_read, AttentionDims, ReadDims};
use super::delta_rule::{chunked, read, DeltaLayout, HeadDims, HeadInputs};
use super::matmul::Precision;
use super::norm::L2Groups;
use super::{activation, conv, matmul, norm, rope};
use crate::backend::gpu::GpuError;
use crate::backend::Backend;
use crate::tensor::Weight;

/// The CPU backend (multi-threaded with rayon), at a precision of its linear layers.
#[derive(Clone, Copy, Debug, Default)]
pub struct Cpu {
    precision: Precision,
}

impl Cpu {
    pub fn new(precision: Precision) -> Self {
        Self { precision }
    }

    pub fn precision(&self) -> Precision {
        self.precision
    }
}

impl Backend for Cpu {
    type Tensor = Vec<f32>;
    type Weight = Weight;
    type Flags = Option<Vec<bool>>;

    fn weight(&self, w: &Weight) -> Weight {
        match self.precision {
            Precision::F32 => w.clone(),
            Precision::Bf16 => w.for_bf16_products(),
        }
    }

    fn upload(&self, data: &[f32]) -> Vec<f32> {
        data.to_vec()
    }

    fn input(&self, data: &[f32]) -> Vec<f32> {
        data.to_vec()
    }

    fn flags(&self, flags: &[bool]) -> Option<Vec<bool>> {
        // All valid reads as no mask, which the kernels skip.
        (!flags.iter().all(|&f| f)).then(|| flags.to_vec())
    }

    fn download(&self, t: &Vec<f32>) -> Result<Vec<f32>, GpuError> {
        Ok(t.clone())
    }

    fn zeros(&self, len: usize) -> Vec<f32> {
        vec![0.0; len]
    }

    fn len(&self, t: &Vec<f32>) -> usize {
        t.len()
    }

    fn duplicate(&self, t: &Vec<f32>) -> Vec<f32> {
        t.clone()
    }

    fn slice(&self, t: &Vec<f32>, at: usize, len: usize) -> Vec<f32> {
        t[at..at + len].to_vec()
    }

    fn copy_into(
        &self,
        src: &Vec<f32>,
        src_at: usize,
        dst: &mut Vec<f32>,
        dst_at: usize,
        len: usize,
    ) {
        dst[dst_at..dst_at + len].copy_from_slice(&src[src_at..src_at + len]);
    }

    fn binding_limit(&self) -> Option<u64> {
        None
    }

    fn linear(&self, x: &Vec<f32>, rows: usize, w: &Weight, bias: Option<&Vec<f32>>) -> Vec<f32> {
        let mut y = vec![0.0f32; rows * w.shape[0]];
        matmul::linear(x, rows, w, bias.map(|b| &b[..]), &mut y);
        y
    }

    fn add(&self, a: &mut Vec<f32>, b: &Vec<f32>) {
        a.iter_mut().zip(b).for_each(|(a, b)| *a += b);
    }

    fn zero_masked(&self, x: &mut Vec<f32>, mask: &Vec<f32>) {
        x.iter_mut()
            .zip(mask)
            .filter(|(_, &m)| m == 0.0)
            .for_each(|(v, _)| *v = 0.0);
    }

    fn swiglu(&self, gate: &mut Vec<f32>, up: &Vec<f32>) {
        activation::swiglu(gate, up);
    }

    fn silu(&self, x: &mut Vec<f32>) {
        activation::silu_inplace(x);
    }

    fn gelu(&self, x: &mut Vec<f32>, kind: activation::Gelu) {
        activation::gelu_inplace(x, kind);
    }

    fn sigmoid_gate(&self, x: &mut Vec<f32>, gate: &Vec<f32>) {
        activation::sigmoid_gate(x, gate);
    }

    fn rms_norm(&self, x: &mut Vec<f32>, weight: &Vec<f32>, eps: f32, offset: f32) {
        norm::rms_norm(x, weight, eps, offset);
    }

    fn gated_rms_norm(&self, x: &mut Vec<f32>, z: &Vec<f32>, weight: &Vec<f32>, eps: f32) {
        norm::gated_rms_norm(x, z, weight, eps);
    }

    fn layer_norm(&self, x: &mut Vec<f32>, weight: &Vec<f32>, bias: &Vec<f32>, eps: f32) {
        norm::layer_norm(x, weight, bias, eps);
    }

    fn l2_norm(&self, x: &mut Vec<f32>, groups: L2Groups, eps: f32) {
        norm::l2_norm_groups(x, groups, eps);
    }

    fn split_heads(&self, x: &Vec<f32>, d: usize) -> (Vec<f32>, Vec<f32>) {
        let mut q = Vec::with_capacity(x.len() / 2);
        let mut gate = Vec::with_capacity(x.len() / 2);
        for head in x.chunks_exact(2 * d) {
            q.extend_from_slice(&head[..d]);
            gate.extend_from_slice(&head[d..]);
        }
        (q, gate)
    }

    fn rope(
        &self,
        x: &mut Vec<f32>,
        heads: usize,
        d: usize,
        half: usize,
        cos: &Vec<f32>,
        sin: &Vec<f32>,
    ) {
        rope::apply_rope(x, heads, d, half, cos, sin);
    }

    fn attention(
        &self,
        q: &Vec<f32>,
        k: &Vec<f32>,
        v: &Vec<f32>,
        key_valid: &Option<Vec<bool>>,
        dims: AttentionDims,
        scale: f32,
    ) -> Result<Vec<f32>, GpuError> {
        let mut out = vec![0.0f32; dims.batch * dims.seq * dims.heads * dims.head_dim];
        attention(q, k, v, key_valid.as_deref(), dims, scale, &mut out);
        Ok(out)
    }

    fn attention_read(
        &self,
        q: &Vec<f32>,
        k: &Vec<f32>,
        v: &Vec<f32>,
        ctx_k: &Vec<f32>,
        ctx_v: &Vec<f32>,
        dims: ReadDims,
        scale: f32,
    ) -> Result<Vec<f32>, GpuError> {
        let mut out = vec![0.0f32; dims.queries * dims.heads * dims.head_dim];
        attention_read(q, k, v, ctx_k, ctx_v, dims, scale, &mut out);
        Ok(out)
    }

    fn delta_gates(
        &self,
        b: &mut Vec<f32>,
        a: &Vec<f32>,
        dt_bias: &Vec<f32>,
        neg_a: &Vec<f32>,
    ) -> Vec<f32> {
        b.iter_mut().for_each(|x| *x = activation::sigmoid(*x));
        a.chunks_exact(dt_bias.len())
            .flat_map(|row| {
                row.iter()
                    .zip(dt_bias)
                    .zip(neg_a)
                    .map(|((&a, &dt), &na)| na * activation::softplus(a + dt))
            })
            .collect()
    }

    fn causal_conv1d_silu(
        &self,
        x: &Vec<f32>,
        seq: usize,
        channels: usize,
        weight: &Vec<f32>,
        kernel: usize,
    ) -> Vec<f32> {
        let mut out = vec![0.0f32; x.len()];
        for (i, o) in x
            .chunks_exact(seq * channels)
            .zip(out.chunks_exact_mut(seq * channels))
        {
            conv::causal_conv1d_silu(i, channels, weight, kernel, o);
        }
        out
    }

    fn causal_conv1d_silu_read(
        &self,
        window: &Vec<f32>,
        x: &Vec<f32>,
        channels: usize,
        weight: &Vec<f32>,
        kernel: usize,
    ) -> Vec<f32> {
        conv::causal_conv1d_silu_read(window, x, channels, weight, kernel)
    }

    fn delta_prefill(
        &self,
        mixed: &Vec<f32>,
        g: &Vec<f32>,
        beta: &Vec<f32>,
        layout: DeltaLayout,
        batch: usize,
        seq: usize,
    ) -> Result<(Vec<f32>, Vec<f32>), GpuError> {
        let DeltaLayout { nv, dk, dv, .. } = layout;
        let heads: Vec<(Vec<f32>, Vec<f32>)> = (0..batch * nv)
            .into_par_iter()
            .map(|task| {
                let (b, h) = (task / nv, task % nv);
                let rows = b * seq..(b + 1) * seq;
                let head = head_inputs(mixed, g, beta, layout, rows, h);
                let inputs = as_inputs(&head);
                let mut state = vec![0.0f32; dk * dv];
                let mut out = vec![0.0f32; seq * dv];
                chunked(&inputs, HeadDims { seq, dk, dv }, &mut state, &mut out);
                (state, out)
            })
            .collect();
        let mut out = vec![0.0f32; batch * seq * nv * dv];
        let mut state = Vec::with_capacity(batch * nv * dk * dv);
        for (task, (s, o)) in heads.into_iter().enumerate() {
            let (b, h) = (task / nv, task % nv);
            scatter_head(&mut out[b * seq * nv * dv..], &o, nv, dv, h);
            state.extend(s);
        }
        Ok((state, out))
    }

    fn delta_read(
        &self,
        mixed: &Vec<f32>,
        g: &Vec<f32>,
        beta: &Vec<f32>,
        layout: DeltaLayout,
        rows: usize,
        state: &Vec<f32>,
    ) -> Result<Vec<f32>, GpuError> {
        let DeltaLayout { nv, dk, dv, .. } = layout;
        let heads: Vec<Vec<f32>> = (0..nv)
            .into_par_iter()
            .map(|h| {
                let head = head_inputs(mixed, g, beta, layout, 0..rows, h);
                let inputs = as_inputs(&head);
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
        let mut out = vec![0.0f32; rows * nv * dv];
        for (h, o) in heads.iter().enumerate() {
            scatter_head(&mut out, o, nv, dv, h);
        }
        Ok(out)
    }
}

/// Value head `h`'s inputs to the delta rule over token `rows` of the conv output `mixed`
/// (q and k already L2-normed) and the gates `[*, nv]`: q, k of key head `h / (nv / nk)`,
/// v, g and beta of head `h`.
fn head_inputs(
    mixed: &[f32],
    g: &[f32],
    beta: &[f32],
    layout: DeltaLayout,
    rows: std::ops::Range<usize>,
    h: usize,
) -> [Vec<f32>; 5] {
    let DeltaLayout { nk, nv, dk, dv } = layout;
    let conv_dim = 2 * nk * dk + nv * dv;
    let kh = h / (nv / nk);
    let mixed = &mixed[rows.start * conv_dim..rows.end * conv_dim];
    let gates = |x: &[f32]| gather_columns(&x[rows.start * nv..rows.end * nv], nv, h, 1);
    [
        gather_columns(mixed, conv_dim, kh * dk, dk),
        gather_columns(mixed, conv_dim, nk * dk + kh * dk, dk),
        gather_columns(mixed, conv_dim, 2 * nk * dk + h * dv, dv),
        gates(g),
        gates(beta),
    ]
}

fn as_inputs(head: &[Vec<f32>; 5]) -> HeadInputs<'_> {
    let [q, k, v, g, beta] = head;
    HeadInputs { q, k, v, g, beta }
}

/// Columns `offset .. offset + width` of every row of a row-major matrix with `cols` columns.
fn gather_columns(src: &[f32], cols: usize, offset: usize, width: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(src.len() / cols * width);
    for row in src.chunks_exact(cols) {
        out.extend_from_slice(&row[offset..offset + width]);
    }
    out
}

/// Head `h`'s rows `[T, dv]` into `out [T, nv, dv]`.
fn scatter_head(out: &mut [f32], head: &[f32], nv: usize, dv: usize, h: usize) {
    for (t, row) in head.chunks_exact(dv).enumerate() {
        out[(t * nv + h) * dv..][..dv].copy_from_slice(row);
    }
}
