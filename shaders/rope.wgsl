// RoPE in place on x[tokens, heads, head_dim]: for i < half,
// (x_i, x_{i+half}) <- (x_i cos - x_{i+half} sin, x_{i+half} cos + x_i sin), with cos/sin
// tables [tokens, half] built on the host from the (multi-section) position rows.

struct Params {
    tokens: u32,
    heads: u32,
    head_dim: u32,
    half: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> cos_t: array<f32>;
@group(0) @binding(2) var<storage, read> sin_t: array<f32>;
@group(0) @binding(3) var<storage, read_write> x: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let idx = gid.x + gid.y * nwg.x * 64u;
    let total = p.tokens * p.heads * p.half;
    if (idx >= total) {
        return;
    }
    let i = idx % p.half;
    let th = idx / p.half;
    let t = th / p.heads;
    let base = th * p.head_dim;
    let c = cos_t[t * p.half + i];
    let s = sin_t[t * p.half + i];
    let a = x[base + i];
    let b = x[base + i + p.half];
    x[base + i] = a * c - b * s;
    x[base + i + p.half] = b * c + a * s;
}
