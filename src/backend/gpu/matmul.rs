//! `linear` on the GPU: `y[m, n] = x[m, k] · w[n, k]ᵀ (+ bias)` (shaders/matmul.wgsl).

use super::device::{GpuBuffer, Shader};
use super::Gpu;

const SHADER: Shader = Shader {
    name: "matmul",
    source: include_str!("../../../shaders/matmul.wgsl"),
};
const TILE: usize = 64;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    m: u32,
    n: u32,
    k: u32,
    has_bias: u32,
}

/// Records `y = x wᵀ (+ bias)`; `y` must hold `m * n` values.
#[allow(clippy::too_many_arguments)]
pub fn linear(
    gpu: &Gpu,
    x: &GpuBuffer,
    m: usize,
    w: &GpuBuffer,
    n: usize,
    k: usize,
    bias: Option<&GpuBuffer>,
    y: &GpuBuffer,
) {
    let params = Params {
        m: m as u32,
        n: n as u32,
        k: k as u32,
        has_bias: u32::from(bias.is_some()),
    };
    let bias = bias.unwrap_or(w);
    let groups = [n.div_ceil(TILE) as u32, m.div_ceil(TILE) as u32, 1];
    gpu.dispatch(
        SHADER,
        "main",
        bytemuck::bytes_of(&params),
        &[x, w, bias, y],
        groups,
    );
}
