// L2 normalisation of groups of `dim` values inside rows: for each row r of x (row stride
// `stride`) and each group g < `groups` starting at column `first + g * dim`:
// x = x / sqrt(sum(x^2) + eps) * (scale_a for groups < split, else scale_b).
// Used on the q and k columns of the Gated DeltaNet conv output, in place.

struct Params {
    rows: u32,
    stride: u32,
    first: u32,
    dim: u32,
    groups: u32,
    split: u32,
    eps: f32,
    scale_a: f32,
    scale_b: f32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read_write> x: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 64u;
    if (i >= p.rows * p.groups) {
        return;
    }
    let r = i / p.groups;
    let g = i % p.groups;
    let base = r * p.stride + p.first + g * p.dim;
    var ss = 0.0;
    for (var e = 0u; e < p.dim; e++) {
        let v = x[base + e];
        ss = fma(v, v, ss);
    }
    var scale = p.scale_b;
    if (g < p.split) {
        scale = p.scale_a;
    }
    let inv = inverseSqrt(ss + p.eps) * scale;
    for (var e = 0u; e < p.dim; e++) {
        x[base + e] = x[base + e] * inv;
    }
}
