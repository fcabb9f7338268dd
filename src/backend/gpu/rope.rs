//! RoPE on the GPU from host-built cos/sin tables (shaders/rope.wgsl).

use super::device::{groups_1d, GpuBuffer, Shader};
use super::Gpu;

const SHADER: Shader = Shader {
    name: "rope",
    source: include_str!("../../../shaders/rope.wgsl"),
};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    tokens: u32,
    heads: u32,
    head_dim: u32,
    half: u32,
}

/// Rotates `x[tokens, heads, head_dim]` in place, as `cpu::rope::apply_rope`.
pub fn apply_rope(
    gpu: &Gpu,
    x: &GpuBuffer,
    heads: usize,
    head_dim: usize,
    half: usize,
    cos: &GpuBuffer,
    sin: &GpuBuffer,
) {
    let tokens = x.len / (heads * head_dim);
    let params = Params {
        tokens: tokens as u32,
        heads: heads as u32,
        head_dim: head_dim as u32,
        half: half as u32,
    };
    gpu.dispatch(
        SHADER,
        "main",
        bytemuck::bytes_of(&params),
        &[cos, sin, x],
        groups_1d(tokens * heads * half, 64),
    );
}
