// In place over rows of `dim`: x = w * x_hat * silu(z), the Gated DeltaNet output norm.
// One workgroup of 64 per row (rows are one head wide, 128 values at Qwen3.5's sizes); the sum of
// squares is reduced by `run_sum` (reduce_*.wgsl, appended).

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

const RED: u32 = 64u;

@compute @workgroup_size(RED)
fn main(@builtin(workgroup_id) wg: vec3<u32>, lanes: Lanes) {
    let r = wg.x + wg.y * 65535u;
    if (r >= p.rows) {
        return;
    }
    let base = r * p.dim;
    var ss = 0.0;
    for (var e = lanes.lid; e < p.dim; e += RED) {
        let v = x[base + e];
        ss = fma(v, v, ss);
    }
    let inv = inverseSqrt(run_sum(lanes, ss, RED) / f32(p.dim) + p.eps);
    for (var e = lanes.lid; e < p.dim; e += RED) {
        let g = z[base + e];
        x[base + e] = w[e] * (x[base + e] * inv) * (g / (1.0 + exp(-g)));
    }
}
