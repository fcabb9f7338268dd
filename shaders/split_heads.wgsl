// Qwen3.5's q_proj output holds, per head, the queries then the output-gate logits:
// src [rows, heads, 2 * d] -> q [rows, heads, d], gate [rows, heads, d].

struct Params {
    n: u32, // rows * heads * d
    d: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> src: array<f32>;
@group(0) @binding(2) var<storage, read_write> q: array<f32>;
@group(0) @binding(3) var<storage, read_write> gate: array<f32>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 256u;
    if (i >= p.n) {
        return;
    }
    let head = i / p.d;
    let e = i % p.d;
    q[i] = src[head * 2u * p.d + e];
    gate[i] = src[head * 2u * p.d + p.d + e];
}
