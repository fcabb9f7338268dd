//! Causal depthwise conv1d + SiLU on the GPU (shaders/conv.wgsl).

use super::device::{groups_1d, GpuBuffer, Shader};
use super::Gpu;

const SHADER: Shader = Shader {
    name: "conv",
    source: include_str!("../../../shaders/conv.wgsl"),
};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    n: u32,
    seq: u32,
    channels: u32,
    kernel: u32,
}

/// As `cpu::conv::causal_conv1d_silu` over every sequence of `x [B, T, C]`; `weight [C, K]`.
pub fn causal_conv1d_silu(
    gpu: &Gpu,
    x: &GpuBuffer,
    seq: usize,
    channels: usize,
    weight: &GpuBuffer,
    kernel: usize,
    out: &GpuBuffer,
) {
    let params = Params {
        n: x.len as u32,
        seq: seq as u32,
        channels: channels as u32,
        kernel: kernel as u32,
    };
    gpu.dispatch(
        SHADER,
        "main",
        bytemuck::bytes_of(&params),
        &[x, weight, out],
        groups_1d(x.len, 256),
    );
}

const READ: Shader = Shader {
    name: "conv_read",
    source: include_str!("../../../shaders/conv_read.wgsl"),
};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct ReadParams {
    n: u32,
    channels: u32,
    kernel: u32,
    pad: u32,
}

/// As `cpu::conv::causal_conv1d_silu_read`: single tokens `x [M, C]` after `window [K - 1, C]`.
pub fn causal_conv1d_silu_read(
    gpu: &Gpu,
    window: &GpuBuffer,
    x: &GpuBuffer,
    channels: usize,
    weight: &GpuBuffer,
    kernel: usize,
    out: &GpuBuffer,
) {
    let params = ReadParams {
        n: x.len as u32,
        channels: channels as u32,
        kernel: kernel as u32,
        pad: 0,
    };
    gpu.dispatch(
        READ,
        "main",
        bytemuck::bytes_of(&params),
        &[window, x, weight, out],
        groups_1d(x.len, 256),
    );
}
