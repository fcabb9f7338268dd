//! GQA attention (causal or over all keys) with a key mask and an online softmax, over blocks of query tokens
//! (shaders/attention.wgsl), and query reads, one query per workgroup
//! (shaders/attention_read.wgsl).

use crate::backend::cpu::attention::{AttentionDims, ReadDims};

use super::device::{reducing, GpuBuffer, GpuError, Reducing, Shader};
use super::Gpu;

const SHADER: Shader = Shader {
    name: "attention",
    source: include_str!("../../../shaders/attention.wgsl"),
};
/// Query tokens per workgroup of shaders/attention.wgsl.
const QUERY_BLOCK: usize = 8;
/// Features per head the kernel holds: 4 per thread of 64.
const MAX_HEAD_DIM: usize = 256;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    seq: u32,
    heads: u32,
    kv_heads: u32,
    head_dim: u32,
    scale: f32,
    tokens: u32,
    keys: u32,
    causal: u32,
}

/// As `cpu::attention::attention`; `key_valid` holds one u32 per key (1 = valid).
#[allow(clippy::too_many_arguments)]
pub fn attention(
    gpu: &Gpu,
    q: &GpuBuffer,
    k: &GpuBuffer,
    v: &GpuBuffer,
    key_valid: &GpuBuffer,
    dims: AttentionDims,
    scale: f32,
    out: &GpuBuffer,
) -> Result<(), GpuError> {
    if dims.head_dim > MAX_HEAD_DIM {
        return Err(GpuError::Unsupported {
            op: "attention",
            reason: format!("head_dim {} > {MAX_HEAD_DIM}", dims.head_dim),
        });
    }
    if dims.keys == 0 || (dims.causal && dims.keys != dims.seq) {
        return Err(GpuError::Unsupported {
            op: "attention",
            reason: format!(
                "{} keys for {} queries (causal: {})",
                dims.keys, dims.seq, dims.causal
            ),
        });
    }
    let tokens = dims.batch * dims.seq;
    let params = Params {
        seq: dims.seq as u32,
        heads: dims.heads as u32,
        kv_heads: dims.kv_heads as u32,
        head_dim: dims.head_dim as u32,
        scale,
        tokens: tokens as u32,
        keys: dims.keys as u32,
        causal: u32::from(dims.causal),
    };
    let blocks = dims.batch * dims.seq.div_ceil(QUERY_BLOCK);
    let groups = [
        blocks.min(65535) as u32,
        dims.heads as u32,
        blocks.div_ceil(65535) as u32,
    ];
    gpu.dispatch(
        SHADER,
        "main",
        bytemuck::bytes_of(&params),
        &[q, k, v, key_valid, out],
        groups,
    );
    Ok(())
}

const SPLIT: Shader = Shader {
    name: "split_heads",
    source: include_str!("../../../shaders/split_heads.wgsl"),
};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct SplitParams {
    n: u32,
    d: u32,
    pad: [u32; 2],
}

/// Qwen3.5's `q_proj` output `[rows, heads, 2d]` (queries, then gate logits, per head) into
/// `q` and `gate`, `[rows, heads, d]` each.
pub fn split_heads(gpu: &Gpu, src: &GpuBuffer, d: usize, q: &GpuBuffer, gate: &GpuBuffer) {
    let params = SplitParams {
        n: q.len as u32,
        d: d as u32,
        pad: [0; 2],
    };
    gpu.dispatch(
        SPLIT,
        "main",
        bytemuck::bytes_of(&params),
        &[src, q, gate],
        super::device::groups_1d(q.len, 256),
    );
}

const READ: Reducing = reducing!("attention_read", "shaders/attention_read.wgsl");

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct ReadParams {
    context: u32,
    heads: u32,
    kv_heads: u32,
    head_dim: u32,
    scale: f32,
    queries: u32,
    pad: [u32; 2],
}

/// As `cpu::attention::attention_read`: each query attends to the cached context keys and to
/// its own key.
#[allow(clippy::too_many_arguments)]
pub fn attention_read(
    gpu: &Gpu,
    q: &GpuBuffer,
    k: &GpuBuffer,
    v: &GpuBuffer,
    ctx_k: &GpuBuffer,
    ctx_v: &GpuBuffer,
    dims: ReadDims,
    scale: f32,
    out: &GpuBuffer,
) -> Result<(), GpuError> {
    if dims.head_dim > MAX_HEAD_DIM {
        return Err(GpuError::Unsupported {
            op: "attention_read",
            reason: format!("head_dim {} > {MAX_HEAD_DIM}", dims.head_dim),
        });
    }
    let params = ReadParams {
        context: dims.context as u32,
        heads: dims.heads as u32,
        kv_heads: dims.kv_heads as u32,
        head_dim: dims.head_dim as u32,
        scale,
        queries: dims.queries as u32,
        pad: [0; 2],
    };
    let groups = [
        dims.queries.min(65535) as u32,
        dims.heads as u32,
        dims.queries.div_ceil(65535) as u32,
    ];
    gpu.dispatch(
        gpu.reducing(READ),
        "main",
        bytemuck::bytes_of(&params),
        &[q, k, v, ctx_k, ctx_v, out],
        groups,
    );
    Ok(())
}
