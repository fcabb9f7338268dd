// In place over rows of `dim`: x = (x - mean) / sqrt(var + eps) * w + b (biased variance, as
// nn.LayerNorm). One thread per row: rows are a waypoint latent wide.

struct Params {
    rows: u32,
    dim: u32,
    eps: f32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> w: array<f32>;
@group(0) @binding(2) var<storage, read> b: array<f32>;
@group(0) @binding(3) var<storage, read_write> x: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let r = gid.x + gid.y * nwg.x * 64u;
    if (r >= p.rows) {
        return;
    }
    let base = r * p.dim;
    var mean = 0.0;
    for (var e = 0u; e < p.dim; e++) {
        mean += x[base + e];
    }
    mean /= f32(p.dim);
    var var_sum = 0.0;
    for (var e = 0u; e < p.dim; e++) {
        let d = x[base + e] - mean;
        var_sum = fma(d, d, var_sum);
    }
    let inv = inverseSqrt(var_sum / f32(p.dim) + p.eps);
    for (var e = 0u; e < p.dim; e++) {
        x[base + e] = (x[base + e] - mean) * inv * w[e] + b[e];
    }
}
