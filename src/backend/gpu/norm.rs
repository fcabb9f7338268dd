//! RMSNorm on the GPU (shaders/rms_norm.wgsl).

use super::device::{groups_1d, GpuBuffer, Shader};
use super::Gpu;

const SHADER: Shader = Shader {
    name: "rms_norm",
    source: include_str!("../../../shaders/rms_norm.wgsl"),
};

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
        SHADER,
        "main",
        bytemuck::bytes_of(&params),
        &[weight, x],
        groups_1d(rows, 1),
    );
}
