// In place over rows of `dim`: x = w * x_hat * silu(z), the Gated DeltaNet output norm.
// One thread per row (rows are one head wide, 128 values at Qwen3.5's sizes).

struct Params {
    rows: u32,
    dim: u32,
    eps: f32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> w: array<f32>;
@group(0) @binding(2) var<storage, read> z: array<f32>;
@group(0) @binding(3) var<storage, read_write> x: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let r = gid.x + gid.y * nwg.x * 64u;
    if (r >= p.rows) {
        return;
    }
    let base = r * p.dim;
    var ss = 0.0;
    for (var e = 0u; e < p.dim; e++) {
        let v = x[base + e];
        ss = fma(v, v, ss);
    }
    let inv = inverseSqrt(ss / f32(p.dim) + p.eps);
    for (var e = 0u; e < p.dim; e++) {
        let g = z[base + e];
        x[base + e] = w[e] * (x[base + e] * inv) * (g / (1.0 + exp(-g)));
    }
}
