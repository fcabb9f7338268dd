// In place over rows of `dim`: x = x / rms(x) * (offset + w). offset 0 is Qwen3's `w * x_hat`,
// offset 1 Qwen3.5's `(1 + w) * x_hat`. One workgroup per row; the sum of squares is reduced in
// workgroup memory.

struct Params {
    rows: u32,
    dim: u32,
    eps: f32,
    offset: f32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> w: array<f32>;
@group(0) @binding(2) var<storage, read_write> x: array<f32>;

var<workgroup> partial: array<f32, 256>;

@compute @workgroup_size(256)
fn main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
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
    partial[lid] = ss;
    workgroupBarrier();
    for (var s = 128u; s > 0u; s >>= 1u) {
        if (lid < s) {
            partial[lid] += partial[lid + s];
        }
        workgroupBarrier();
    }
    let r = inverseSqrt(partial[0] / f32(p.dim) + p.eps);
    for (var i = lid; i < p.dim; i += 256u) {
        x[base + i] = x[base + i] * r * (p.offset + w[i]);
    }
}
