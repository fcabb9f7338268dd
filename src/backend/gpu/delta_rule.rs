//! The Gated DeltaNet gates and delta rule on the GPU (shaders/delta_gates.wgsl,
//! shaders/delta_rule.wgsl). The prefill is the CPU's chunked form: every chunk's pair products
//! and triangular solves at once, then one pass over the chunks per head that carries the state.

use super::device::{groups_1d, GpuBuffer, GpuError, Shader};
use super::Gpu;
pub use crate::backend::cpu::delta_rule::DeltaLayout;

const GATES: Shader = Shader {
    name: "delta_gates",
    source: include_str!("../../../shaders/delta_gates.wgsl"),
};
const RULE: Shader = Shader {
    name: "delta_rule",
    source: include_str!("../../../shaders/delta_rule.wgsl"),
};
const MAX_DK: usize = 256;
const MAX_DV: usize = 128;
/// Tokens per chunk and value columns per scan workgroup, as in the shader.
const CHUNK: usize = 64;
const SCAN_COLUMNS: usize = 8;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct GateParams {
    n: u32,
    nv: u32,
    pad: [u32; 2],
}

/// `b <- sigmoid(b)` (beta) in place and `g = neg_a * softplus(a + dt_bias)`, over `[rows, nv]`.
pub fn gates(
    gpu: &Gpu,
    b: &GpuBuffer,
    a: &GpuBuffer,
    dt_bias: &GpuBuffer,
    neg_a: &GpuBuffer,
    g: &GpuBuffer,
) {
    let params = GateParams {
        n: b.len as u32,
        nv: dt_bias.len as u32,
        pad: [0; 2],
    };
    gpu.dispatch(
        GATES,
        "main",
        bytemuck::bytes_of(&params),
        &[a, dt_bias, neg_a, b, g],
        groups_1d(b.len, 256),
    );
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct RuleParams {
    seq: u32,
    conv_dim: u32,
    key_dim: u32,
    nv: u32,
    group: u32,
    dk: u32,
    dv: u32,
    chunks: u32,
}

fn rule_params(l: DeltaLayout, seq: usize) -> Result<RuleParams, GpuError> {
    if l.dk > MAX_DK || l.dv > MAX_DV {
        return Err(GpuError::Unsupported {
            op: "delta_rule",
            reason: format!("dk {} > {MAX_DK} or dv {} > {MAX_DV}", l.dk, l.dv),
        });
    }
    Ok(RuleParams {
        seq: seq as u32,
        conv_dim: (2 * l.nk * l.dk + l.nv * l.dv) as u32,
        key_dim: (l.nk * l.dk) as u32,
        nv: l.nv as u32,
        group: (l.nv / l.nk) as u32,
        dk: l.dk as u32,
        dv: l.dv as u32,
        chunks: seq.div_ceil(CHUNK) as u32,
    })
}

fn pairs_len(heads: usize, chunks: usize) -> usize {
    heads * chunks * 2 * CHUNK * CHUNK
}

fn uw_len(layout: &DeltaLayout, heads: usize, chunks: usize) -> usize {
    heads * chunks * CHUNK * (layout.dv + layout.dk)
}

/// The values of the largest buffer [`prefill`] makes for `batch` sequences of `seq` tokens
/// (besides its inputs and outputs).
pub fn scratch_len(layout: &DeltaLayout, batch: usize, seq: usize) -> usize {
    let (heads, chunks) = (batch * layout.nv, seq.div_ceil(CHUNK));
    pairs_len(heads, chunks).max(uw_len(layout, heads, chunks))
}

/// Every (sequence, head) of `mixed [B, T, conv_dim]` from a zero state: `out [B, T, nv, dv]`
/// and the final `state [B, nv, dk, dv]`.
#[allow(clippy::too_many_arguments)]
pub fn prefill(
    gpu: &Gpu,
    mixed: &GpuBuffer,
    g: &GpuBuffer,
    beta: &GpuBuffer,
    layout: DeltaLayout,
    batch: usize,
    seq: usize,
    state: &GpuBuffer,
    out: &GpuBuffer,
) -> Result<(), GpuError> {
    let params = rule_params(layout, seq)?;
    let heads = batch * layout.nv;
    let chunks = params.chunks as usize;
    let pairs = gpu.output(pairs_len(heads, chunks));
    let uw = gpu.output(uw_len(&layout, heads, chunks));
    let params = bytemuck::bytes_of(&params);
    gpu.dispatch_at(
        RULE,
        "chunk_prepare",
        params,
        &[(1, mixed), (2, g), (3, beta), (6, &pairs), (7, &uw)],
        [chunks as u32, heads as u32, 1],
    );
    gpu.dispatch_at(
        RULE,
        "chunk_scan",
        params,
        &[
            (1, mixed),
            (2, g),
            (4, state),
            (5, out),
            (6, &pairs),
            (7, &uw),
        ],
        [layout.dv.div_ceil(SCAN_COLUMNS) as u32, heads as u32, 1],
    );
    Ok(())
}

/// Each of the `m` tokens of `mixed [M, conv_dim]` takes one step from `state [nv, dk, dv]`,
/// alone, as `cpu::delta_rule::read` per head: `out [M, nv, dv]`.
#[allow(clippy::too_many_arguments)]
pub fn read(
    gpu: &Gpu,
    mixed: &GpuBuffer,
    g: &GpuBuffer,
    beta: &GpuBuffer,
    layout: DeltaLayout,
    m: usize,
    state: &GpuBuffer,
    out: &GpuBuffer,
) -> Result<(), GpuError> {
    let params = rule_params(layout, m)?;
    let groups = [
        layout.nv as u32,
        m.min(65535) as u32,
        m.div_ceil(65535) as u32,
    ];
    gpu.dispatch(
        RULE,
        "read_step",
        bytemuck::bytes_of(&params),
        &[mixed, g, beta, state, out],
        groups,
    );
    Ok(())
}
