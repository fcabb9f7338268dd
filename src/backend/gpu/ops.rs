//! The GPU as a [`Backend`]: tensors are device buffers (taken from the pool per call, so that
//! the steady state allocates nothing), weights uploaded once as f16 where the adapter stores
//! weights so, else f32, and each op is its WGSL kernel's dispatch in this folder.

use super::matmul::{GpuWeight, WeightStorage};
use super::{activation, attention, conv, delta_rule, matmul, norm, rope};
use super::{Gpu, GpuBuffer, GpuError};
use crate::backend::cpu::activation::Gelu;
use crate::backend::cpu::attention::{AttentionDims, ReadDims};
use crate::backend::cpu::delta_rule::DeltaLayout;
use crate::backend::cpu::norm::L2Groups;
use crate::backend::Backend;
use crate::tensor::Weight;

impl Backend for Gpu {
    type Tensor = GpuBuffer;
    type Weight = GpuWeight;
    type Flags = GpuBuffer;

    fn weight(&self, w: &Weight) -> GpuWeight {
        let storage = if self.f16_weights() {
            WeightStorage::F16
        } else {
            WeightStorage::F32
        };
        GpuWeight::upload(self, &w.to_f32(), w.shape[0], w.shape[1], storage)
    }

    fn upload(&self, data: &[f32]) -> GpuBuffer {
        Gpu::upload(self, data)
    }

    fn input(&self, data: &[f32]) -> GpuBuffer {
        Gpu::input(self, data)
    }

    fn flags(&self, flags: &[bool]) -> GpuBuffer {
        let words: Vec<u32> = flags.iter().map(|&f| u32::from(f)).collect();
        self.input_u32(&words)
    }

    fn download(&self, t: &GpuBuffer) -> Result<Vec<f32>, GpuError> {
        Gpu::download(self, t)
    }

    fn zeros(&self, len: usize) -> GpuBuffer {
        Gpu::zeros(self, len)
    }

    fn len(&self, t: &GpuBuffer) -> usize {
        t.len
    }

    fn duplicate(&self, t: &GpuBuffer) -> GpuBuffer {
        self.copy(t)
    }

    fn slice(&self, t: &GpuBuffer, at: usize, len: usize) -> GpuBuffer {
        let out = self.output(len);
        Gpu::copy_into(self, t, at, &out, 0, len);
        out
    }

    fn copy_into(
        &self,
        src: &GpuBuffer,
        src_at: usize,
        dst: &mut GpuBuffer,
        dst_at: usize,
        len: usize,
    ) {
        Gpu::copy_into(self, src, src_at, dst, dst_at, len);
    }

    fn binding_limit(&self) -> Option<u64> {
        Some(self.max_binding())
    }

    fn linear(
        &self,
        x: &GpuBuffer,
        rows: usize,
        w: &GpuWeight,
        bias: Option<&GpuBuffer>,
    ) -> GpuBuffer {
        let y = self.output(rows * w.n);
        matmul::linear(self, x, rows, w, bias, &y);
        y
    }

    fn add(&self, a: &mut GpuBuffer, b: &GpuBuffer) {
        activation::add(self, a, b);
    }

    fn zero_masked(&self, x: &mut GpuBuffer, mask: &GpuBuffer) {
        activation::mul(self, x, mask);
    }

    fn swiglu(&self, gate: &mut GpuBuffer, up: &GpuBuffer) {
        activation::swiglu(self, gate, up);
    }

    fn silu(&self, x: &mut GpuBuffer) {
        activation::silu(self, x);
    }

    fn gelu(&self, x: &mut GpuBuffer, kind: Gelu) {
        activation::gelu(self, x, kind);
    }

    fn sigmoid_gate(&self, x: &mut GpuBuffer, gate: &GpuBuffer) {
        activation::sigmoid_gate(self, x, gate);
    }

    fn rms_norm(&self, x: &mut GpuBuffer, weight: &GpuBuffer, eps: f32, offset: f32) {
        norm::rms_norm(self, x, weight, eps, offset);
    }

    fn gated_rms_norm(&self, x: &mut GpuBuffer, z: &GpuBuffer, weight: &GpuBuffer, eps: f32) {
        norm::gated_rms_norm(self, x, z, weight, eps);
    }

    fn layer_norm(&self, x: &mut GpuBuffer, weight: &GpuBuffer, bias: &GpuBuffer, eps: f32) {
        norm::layer_norm(self, x, weight, bias, eps);
    }

    fn l2_norm(&self, x: &mut GpuBuffer, groups: L2Groups, eps: f32) {
        norm::l2_norm(self, x, groups, eps);
    }

    fn split_heads(&self, x: &GpuBuffer, d: usize) -> (GpuBuffer, GpuBuffer) {
        let (q, gate) = (self.output(x.len / 2), self.output(x.len / 2));
        attention::split_heads(self, x, d, &q, &gate);
        (q, gate)
    }

    fn rope(
        &self,
        x: &mut GpuBuffer,
        heads: usize,
        d: usize,
        half: usize,
        cos: &GpuBuffer,
        sin: &GpuBuffer,
    ) {
        rope::apply_rope(self, x, heads, d, half, cos, sin);
    }

    fn attention(
        &self,
        q: &GpuBuffer,
        k: &GpuBuffer,
        v: &GpuBuffer,
        key_valid: &GpuBuffer,
        dims: AttentionDims,
        scale: f32,
    ) -> Result<GpuBuffer, GpuError> {
        let out = self.output(dims.batch * dims.seq * dims.heads * dims.head_dim);
        attention::attention(self, q, k, v, key_valid, dims, scale, &out)?;
        Ok(out)
    }

    fn attention_read(
        &self,
        q: &GpuBuffer,
        k: &GpuBuffer,
        v: &GpuBuffer,
        ctx_k: &GpuBuffer,
        ctx_v: &GpuBuffer,
        dims: ReadDims,
        scale: f32,
    ) -> Result<GpuBuffer, GpuError> {
        let out = self.output(dims.queries * dims.heads * dims.head_dim);
        attention::attention_read(self, q, k, v, ctx_k, ctx_v, dims, scale, &out)?;
        Ok(out)
    }

    fn delta_gates(
        &self,
        b: &mut GpuBuffer,
        a: &GpuBuffer,
        dt_bias: &GpuBuffer,
        neg_a: &GpuBuffer,
    ) -> GpuBuffer {
        let g = self.output(b.len);
        delta_rule::gates(self, b, a, dt_bias, neg_a, &g);
        g
    }

    fn causal_conv1d_silu(
        &self,
        x: &GpuBuffer,
        seq: usize,
        channels: usize,
        weight: &GpuBuffer,
        kernel: usize,
    ) -> GpuBuffer {
        let out = self.output(x.len);
        conv::causal_conv1d_silu(self, x, seq, channels, weight, kernel, &out);
        out
    }

    fn causal_conv1d_silu_read(
        &self,
        window: &GpuBuffer,
        x: &GpuBuffer,
        channels: usize,
        weight: &GpuBuffer,
        kernel: usize,
    ) -> GpuBuffer {
        let out = self.output(x.len);
        conv::causal_conv1d_silu_read(self, window, x, channels, weight, kernel, &out);
        out
    }

    fn delta_prefill(
        &self,
        mixed: &GpuBuffer,
        g: &GpuBuffer,
        beta: &GpuBuffer,
        layout: DeltaLayout,
        batch: usize,
        seq: usize,
    ) -> Result<(GpuBuffer, GpuBuffer), GpuError> {
        let DeltaLayout { nv, dk, dv, .. } = layout;
        let (state, out) = (
            self.output(batch * nv * dk * dv),
            self.output(batch * seq * nv * dv),
        );
        delta_rule::prefill(self, mixed, g, beta, layout, batch, seq, &state, &out)?;
        Ok((state, out))
    }

    fn delta_read(
        &self,
        mixed: &GpuBuffer,
        g: &GpuBuffer,
        beta: &GpuBuffer,
        layout: DeltaLayout,
        rows: usize,
        state: &GpuBuffer,
    ) -> Result<GpuBuffer, GpuError> {
        let out = self.output(rows * layout.nv * layout.dv);
        delta_rule::read(self, mixed, g, beta, layout, rows, state, &out)?;
        Ok(out)
    }
}
