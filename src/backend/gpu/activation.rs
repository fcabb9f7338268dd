//! Pointwise ops on the GPU (shaders/activation.wgsl): SwiGLU, the output gate, the residual add;
//! SiLU and the GELUs in place (shaders/silu.wgsl, shaders/gelu.wgsl).

use crate::backend::cpu::activation::Gelu;

use super::device::{groups_1d, GpuBuffer, Shader};
use super::Gpu;

const SHADER: Shader = Shader {
    name: "activation",
    source: include_str!("../../../shaders/activation.wgsl"),
};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    n: u32,
    pad: [u32; 3],
}

fn pointwise(gpu: &Gpu, entry: &'static str, a: &GpuBuffer, b: &GpuBuffer) {
    let params = Params {
        n: a.len as u32,
        pad: [0; 3],
    };
    gpu.dispatch(
        SHADER,
        entry,
        bytemuck::bytes_of(&params),
        &[b, a],
        groups_1d(a.len, 256),
    );
}

/// `gate = silu(gate) * up`.
pub fn swiglu(gpu: &Gpu, gate: &GpuBuffer, up: &GpuBuffer) {
    pointwise(gpu, "swiglu", gate, up);
}

/// `x = x * sigmoid(gate)`.
pub fn sigmoid_gate(gpu: &Gpu, x: &GpuBuffer, gate: &GpuBuffer) {
    pointwise(gpu, "sigmoid_gate", x, gate);
}

/// `a = a + b`.
pub fn add(gpu: &Gpu, a: &GpuBuffer, b: &GpuBuffer) {
    pointwise(gpu, "add", a, b);
}

/// `a = a * b`.
pub fn mul(gpu: &Gpu, a: &GpuBuffer, b: &GpuBuffer) {
    pointwise(gpu, "mul", a, b);
}

const GELU: Shader = Shader {
    name: "gelu",
    source: include_str!("../../../shaders/gelu.wgsl"),
};

/// `x = gelu(x)` in place, in the form `kind`.
pub fn gelu(gpu: &Gpu, x: &GpuBuffer, kind: Gelu) {
    let params = Params {
        n: x.len as u32,
        pad: [0; 3],
    };
    let entry = match kind {
        Gelu::Tanh => "gelu_tanh",
        Gelu::Erf => "gelu_erf",
        Gelu::Quick => "quick_gelu",
    };
    gpu.dispatch(
        GELU,
        entry,
        bytemuck::bytes_of(&params),
        &[x],
        groups_1d(x.len, 256),
    );
}

const SILU: Shader = Shader {
    name: "silu",
    source: include_str!("../../../shaders/silu.wgsl"),
};

/// `x = silu(x)` in place.
pub fn silu(gpu: &Gpu, x: &GpuBuffer) {
    let params = Params {
        n: x.len as u32,
        pad: [0; 3],
    };
    gpu.dispatch(
        SILU,
        "main",
        bytemuck::bytes_of(&params),
        &[x],
        groups_1d(x.len, 256),
    );
}
