//! `linear` on the GPU: `y[m, n] = x[m, k] · w[n, k]ᵀ (+ bias)` (shaders/matmul_core.wgsl,
//! with shaders/matmul.wgsl or shaders/matmul_f16.wgsl for the weights' storage).

use super::device::{GpuBuffer, Shader};
use super::Gpu;

const SHADER: Shader = Shader {
    name: "matmul",
    source: concat!(
        include_str!("../../../shaders/matmul.wgsl"),
        include_str!("../../../shaders/matmul_core.wgsl")
    ),
};
const SHADER_F16: Shader = Shader {
    name: "matmul_f16",
    source: concat!(
        include_str!("../../../shaders/matmul_f16.wgsl"),
        include_str!("../../../shaders/matmul_core.wgsl")
    ),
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

/// The storage type of a weight on the device.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightStorage {
    F32,
    /// Half the memory and bandwidth; needs an adapter with SHADER_F16.
    F16,
}

/// A weight `[n, k]` on the device and how it is stored.
pub struct GpuWeight<'a> {
    pub data: &'a GpuBuffer,
    pub storage: WeightStorage,
    pub n: usize,
    pub k: usize,
}

/// Records `y = x wᵀ (+ bias)` for `x [m, k]`; `y` must hold `m * n` values.
pub fn linear(
    gpu: &Gpu,
    x: &GpuBuffer,
    m: usize,
    w: GpuWeight,
    bias: Option<&GpuBuffer>,
    y: &GpuBuffer,
) {
    let (n, k) = (w.n, w.k);
    let params = Params {
        m: m as u32,
        n: n as u32,
        k: k as u32,
        has_bias: u32::from(bias.is_some()),
    };
    // Without a bias any buffer fills the binding; the kernel does not read it.
    let bias = bias.unwrap_or(x);
    let groups = [n.div_ceil(TILE) as u32, m.div_ceil(TILE) as u32, 1];
    let shader = if w.storage == WeightStorage::F16 {
        SHADER_F16
    } else {
        SHADER
    };
    gpu.dispatch(
        shader,
        "main",
        bytemuck::bytes_of(&params),
        &[x, w.data, bias, y],
        groups,
    );
}
