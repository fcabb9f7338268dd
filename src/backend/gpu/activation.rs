//! Pointwise ops on the GPU (shaders/activation.wgsl): SwiGLU, the output gate, the residual add;
//! SiLU and the GELUs in place (shaders/unary.wgsl).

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

const UNARY: Shader = Shader {
    name: "unary",
    source: include_str!("../../../shaders/unary.wgsl"),
};

/// `x = f(x)` in place, `f` the entry point of shaders/unary.wgsl.
fn unary(gpu: &Gpu, entry: &'static str, x: &GpuBuffer) {
    let params = Params {
        n: x.len as u32,
        pad: [0; 3],
    };
    gpu.dispatch(
        UNARY,
        entry,
        bytemuck::bytes_of(&params),
        &[x],
        groups_1d(x.len, 256),
    );
}

/// `x = gelu(x)` in place, in the form `kind`.
pub fn gelu(gpu: &Gpu, x: &GpuBuffer, kind: Gelu) {
    let entry = match kind {
        Gelu::Tanh => "gelu_tanh",
        Gelu::Erf => "gelu_erf",
        Gelu::Quick => "quick_gelu",
    };
    unary(gpu, entry, x);
}

/// `x = silu(x)` in place.
pub fn silu(gpu: &Gpu, x: &GpuBuffer) {
    unary(gpu, "silu", x);
}
