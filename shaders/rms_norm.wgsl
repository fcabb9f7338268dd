// In place over rows of `dim`: x = x / rms(x) * (offset + w). offset 0 is Qwen3's `w * x_hat`,
// offset 1 Qwen3.5's `(1 + w) * x_hat`. One workgroup per row; the sum of squares is reduced by
// `run_sum` (reduce_*.wgsl, appended).

struct Params {
    rows: u32,
    dim: u32,
    eps: f32,
    offset: f32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> w: array<f32>;
@group(0) @binding(2) var<storage, read_write> x: array<f32>;

const RED: u32 = 256u;

@compute @workgroup_size(RED)
fn main(@builtin(workgroup_id) wg: vec3<u32>, lanes: Lanes) {
    let lid = lanes.lid;
    let row = wg.x + wg.y * 65535u;
    if (row >= p.rows) {
        return;
    }
    let base = row * p.dim;
    var ss = 0.0;
    for (var i = lid; i < p.dim; i += 256u) {
        let v = x[base + i];
        ss = fma(v, v, ss);
    }
    let r = inverseSqrt(run_sum(lanes, ss, RED) / f32(p.dim) + p.eps);
    for (var i = lid; i < p.dim; i += 256u) {
        x[base + i] = x[base + i] * r * (p.offset + w[i]);
    }
}
