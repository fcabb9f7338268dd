// The conv output of M single tokens x [M, C], each read alone after a context whose last
// K - 1 inputs are window [K - 1, C] (oldest first, zeros before the context's start):
// out[m, c] = silu(sum_{j < K-1} w[c, j] window[j, c] + w[c, K-1] x[m, c]).

struct Params {
    n: u32, // M * C
    channels: u32,
    kernel: u32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> window: array<f32>;
@group(0) @binding(2) var<storage, read> x: array<f32>;
@group(0) @binding(3) var<storage, read> w: array<f32>;
@group(0) @binding(4) var<storage, read_write> out: array<f32>;

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 256u;
    if (i >= p.n) {
        return;
    }
    let c = i % p.channels;
    var acc = 0.0;
    for (var j = 0u; j + 1u < p.kernel; j++) {
        acc = fma(w[c * p.kernel + j], window[j * p.channels + c], acc);
    }
    acc = fma(w[c * p.kernel + p.kernel - 1u], x[i], acc);
    out[i] = acc / (1.0 + exp(-acc));
}
