//! Compute backends. `cpu` is the reference path every other backend is checked against.
//!
//! [`Backend`] is the op interface the models are written over, once: a tensor type that lives
//! on the device, a weight type as the device stores it, and the ops the Qwen backbones and
//! GLaM's heads use, each one kernel with its host dispatch (`gpu::*`) and its CPU reference
//! (`cpu::*`). `tests/gpu_ops.rs` checks every GPU kernel against the CPU on random shapes.

pub mod cpu;
pub mod gpu;

pub use cpu::Cpu;

use cpu::activation::Gelu;
use cpu::attention::{AttentionDims, ReadDims};
use cpu::delta_rule::DeltaLayout;
use cpu::norm::L2Groups;
use gpu::GpuError;

use crate::tensor::Weight;

/// The ops of a backend. Tensors are flat f32 arrays, row-major; an op that writes in place takes
/// its tensor `&mut`. Only a device can fail (a refused dispatch, a lost device): the CPU's ops
/// always return `Ok`.
pub trait Backend: Send + Sync {
    /// f32 values on the device.
    type Tensor: Send + Sync;
    /// A linear layer's `[out, in]` weight as the device keeps it.
    type Weight: Send + Sync;
    /// Per-token flags (key validity) as the kernels read them.
    type Flags: Send + Sync;

    /// A checkpoint weight made the device's (uploaded once).
    fn weight(&self, w: &Weight) -> Self::Weight;
    /// Values kept as long as the tensor (weights, norms).
    fn upload(&self, data: &[f32]) -> Self::Tensor;
    /// The values of one call (inputs, RoPE tables).
    fn input(&self, data: &[f32]) -> Self::Tensor;
    fn flags(&self, flags: &[bool]) -> Self::Flags;
    fn download(&self, t: &Self::Tensor) -> Result<Vec<f32>, GpuError>;
    fn zeros(&self, len: usize) -> Self::Tensor;
    fn len(&self, t: &Self::Tensor) -> usize;
    /// A copy of `t`.
    fn duplicate(&self, t: &Self::Tensor) -> Self::Tensor;
    /// Values `at .. at + len` of `t`, as a tensor of their own.
    fn slice(&self, t: &Self::Tensor, at: usize, len: usize) -> Self::Tensor;
    /// `dst[dst_at ..][..len] = src[src_at ..][..len]`.
    fn copy_into(
        &self,
        src: &Self::Tensor,
        src_at: usize,
        dst: &mut Self::Tensor,
        dst_at: usize,
        len: usize,
    );
    /// The largest buffer one kernel binding may hold, in bytes; `None` where there is no such
    /// limit.
    fn binding_limit(&self) -> Option<u64>;

    /// `y = x Wᵀ + b` for `x [rows, in]`.
    fn linear(
        &self,
        x: &Self::Tensor,
        rows: usize,
        w: &Self::Weight,
        bias: Option<&Self::Tensor>,
    ) -> Self::Tensor;
    /// `a += b` over `a`'s values (`b` may hold more).
    fn add(&self, a: &mut Self::Tensor, b: &Self::Tensor);
    /// Elements where `mask` is 0 are set to 0 (padded tokens).
    fn zero_masked(&self, x: &mut Self::Tensor, mask: &Self::Tensor);
    /// `gate = silu(gate) * up`.
    fn swiglu(&self, gate: &mut Self::Tensor, up: &Self::Tensor);
    fn silu(&self, x: &mut Self::Tensor);
    fn gelu(&self, x: &mut Self::Tensor, kind: Gelu);
    /// `x = x * sigmoid(gate)`.
    fn sigmoid_gate(&self, x: &mut Self::Tensor, gate: &Self::Tensor);
    fn rms_norm(&self, x: &mut Self::Tensor, weight: &Self::Tensor, eps: f32, offset: f32);
    fn gated_rms_norm(
        &self,
        x: &mut Self::Tensor,
        z: &Self::Tensor,
        weight: &Self::Tensor,
        eps: f32,
    );
    fn layer_norm(
        &self,
        x: &mut Self::Tensor,
        weight: &Self::Tensor,
        bias: &Self::Tensor,
        eps: f32,
    );
    fn l2_norm(&self, x: &mut Self::Tensor, groups: L2Groups, eps: f32);

    /// Per head of `2 d` values, the first `d` to `q`, the rest to `gate`.
    fn split_heads(&self, x: &Self::Tensor, d: usize) -> (Self::Tensor, Self::Tensor);
    /// RoPE on the first `2 half` dims of each head of `x [rows, heads, d]`.
    #[allow(clippy::too_many_arguments)]
    fn rope(
        &self,
        x: &mut Self::Tensor,
        heads: usize,
        d: usize,
        half: usize,
        cos: &Self::Tensor,
        sin: &Self::Tensor,
    );
    #[allow(clippy::too_many_arguments)]
    /// Attention as `cpu::attention::attention`: causal or over all keys, as `dims` says.
    fn attention(
        &self,
        q: &Self::Tensor,
        k: &Self::Tensor,
        v: &Self::Tensor,
        key_valid: &Self::Flags,
        dims: AttentionDims,
        scale: f32,
    ) -> Result<Self::Tensor, GpuError>;
    #[allow(clippy::too_many_arguments)]
    fn attention_read(
        &self,
        q: &Self::Tensor,
        k: &Self::Tensor,
        v: &Self::Tensor,
        ctx_k: &Self::Tensor,
        ctx_v: &Self::Tensor,
        dims: ReadDims,
        scale: f32,
    ) -> Result<Self::Tensor, GpuError>;

    /// `b = sigmoid(b)` (beta) in place; returns `g = neg_a * softplus(a + dt_bias)`, `[rows, nv]`.
    fn delta_gates(
        &self,
        b: &mut Self::Tensor,
        a: &Self::Tensor,
        dt_bias: &Self::Tensor,
        neg_a: &Self::Tensor,
    ) -> Self::Tensor;
    /// The causal depthwise conv and SiLU over each sequence of `seq` tokens of `x [B*T, C]`.
    fn causal_conv1d_silu(
        &self,
        x: &Self::Tensor,
        seq: usize,
        channels: usize,
        weight: &Self::Tensor,
        kernel: usize,
    ) -> Self::Tensor;
    /// One conv step after `window [K - 1, C]` for each single token of `x [M, C]`.
    fn causal_conv1d_silu_read(
        &self,
        window: &Self::Tensor,
        x: &Self::Tensor,
        channels: usize,
        weight: &Self::Tensor,
        kernel: usize,
    ) -> Self::Tensor;
    /// The delta rule over every (sequence, head) of `mixed [B*T, conv_dim]` from a zero state:
    /// `(state [B, nv, dk, dv], out [B*T, nv, dv])`.
    #[allow(clippy::too_many_arguments)]
    fn delta_prefill(
        &self,
        mixed: &Self::Tensor,
        g: &Self::Tensor,
        beta: &Self::Tensor,
        layout: DeltaLayout,
        batch: usize,
        seq: usize,
    ) -> Result<(Self::Tensor, Self::Tensor), GpuError>;
    /// One step from `state [nv, dk, dv]` for each of the `rows` tokens of `mixed`, alone:
    /// `out [rows, nv, dv]`.
    #[allow(clippy::too_many_arguments)]
    fn delta_read(
        &self,
        mixed: &Self::Tensor,
        g: &Self::Tensor,
        beta: &Self::Tensor,
        layout: DeltaLayout,
        rows: usize,
        state: &Self::Tensor,
    ) -> Result<Self::Tensor, GpuError>;
}
