//! RMSNorm on the GPU (shaders/rms_norm.wgsl).

use super::device::{groups_1d, reducing, GpuBuffer, Reducing, Shader};
pub use crate::backend::cpu::norm::L2Groups;

use super::Gpu;

const SHADER: Reducing = reducing!("rms_norm", "shaders/rms_norm.wgsl");

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    rows: u32,
    dim: u32,
    eps: f32,
    offset: f32,
}

/// In place over rows of `weight.len`: `x = x_hat * (offset + w)`, as `cpu::norm::rms_norm`.
pub fn rms_norm(gpu: &Gpu, x: &GpuBuffer, weight: &GpuBuffer, eps: f32, offset: f32) {
    let dim = weight.len;
    let rows = x.len / dim;
    let params = Params {
        rows: rows as u32,
        dim: dim as u32,
        eps,
        offset,
    };
    gpu.dispatch(
        gpu.reducing(SHADER),
        "main",
        bytemuck::bytes_of(&params),
        &[weight, x],
        groups_1d(rows, 1),
    );
}

const GATED: Reducing = reducing!("gated_rms_norm", "shaders/gated_rms_norm.wgsl");
const L2: Shader = Shader {
    name: "l2_norm",
    source: include_str!("../../../shaders/l2_norm.wgsl"),
};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct RowParams {
    rows: u32,
    dim: u32,
    eps: f32,
    pad: u32,
}

/// In place: `x = w * x_hat * silu(z)` over rows of `weight.len`, as `cpu::norm::gated_rms_norm`.
pub fn gated_rms_norm(gpu: &Gpu, x: &GpuBuffer, z: &GpuBuffer, weight: &GpuBuffer, eps: f32) {
    let rows = x.len / weight.len;
    let params = RowParams {
        rows: rows as u32,
        dim: weight.len as u32,
        eps,
        pad: 0,
    };
    gpu.dispatch(
        gpu.reducing(GATED),
        "main",
        bytemuck::bytes_of(&params),
        &[weight, z, x],
        groups_1d(rows, 1),
    );
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct L2Params {
    rows: u32,
    stride: u32,
    first: u32,
    dim: u32,
    groups: u32,
    split: u32,
    eps: f32,
    scale_a: f32,
    scale_b: f32,
    pad: [u32; 3],
}

/// In place: each group `x = x / sqrt(sum(x^2) + eps) * scale`, as `cpu::norm::l2_norm` per group.
pub fn l2_norm(gpu: &Gpu, x: &GpuBuffer, g: L2Groups, eps: f32) {
    let params = L2Params {
        rows: g.rows as u32,
        stride: g.stride as u32,
        first: g.first as u32,
        dim: g.dim as u32,
        groups: g.groups as u32,
        split: g.split as u32,
        eps,
        scale_a: g.scale_a,
        scale_b: g.scale_b,
        pad: [0; 3],
    };
    gpu.dispatch(
        L2,
        "main",
        bytemuck::bytes_of(&params),
        &[x],
        groups_1d(g.rows * g.groups, 64),
    );
}

const LAYER: Shader = Shader {
    name: "layer_norm",
    source: include_str!("../../../shaders/layer_norm.wgsl"),
};

/// In place over rows of `weight.len`: `x = (x - mean) / sqrt(var + eps) * w + b`, as
/// `cpu::norm::layer_norm`.
pub fn layer_norm(gpu: &Gpu, x: &GpuBuffer, weight: &GpuBuffer, bias: &GpuBuffer, eps: f32) {
    let rows = x.len / weight.len;
    let params = RowParams {
        rows: rows as u32,
        dim: weight.len as u32,
        eps,
        pad: 0,
    };
    gpu.dispatch(
        LAYER,
        "main",
        bytemuck::bytes_of(&params),
        &[weight, bias, x],
        groups_1d(rows, 64),
    );
}
