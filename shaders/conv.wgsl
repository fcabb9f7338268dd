// Causal depthwise conv1d + SiLU over token-major x [B, T, C], weight [C, K]:
// out[b, t, c] = silu(sum_j w[c, j] x[b, t - (K - 1) + j, c]), zeros before each sequence.

struct Params {
    n: u32, // B * T * C
    seq: u32,
    channels: u32,
    kernel: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> x: array<f32>;
@group(0) @binding(2) var<storage, read> w: array<f32>;
@group(0) @binding(3) var<storage, read_write> out: array<f32>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 256u;
    if (i >= p.n) {
        return;
    }
    let c = i % p.channels;
    let bt = i / p.channels;
    let t = bt % p.seq;
    var acc = 0.0;
    for (var j = 0u; j < p.kernel; j++) {
        if (t + j + 1u >= p.kernel) {
            let src_t = t + j + 1u - p.kernel;
            acc = fma(w[c * p.kernel + j], x[(bt - t + src_t) * p.channels + c], acc);
        }
    }
    out[i] = acc / (1.0 + exp(-acc));
}
