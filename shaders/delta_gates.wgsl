// The Gated DeltaNet gates over [rows, nv]: beta = sigmoid(b), g = neg_a * softplus(a + dt_bias)
// with neg_a = -exp(A_log) per head (PyTorch's softplus: linear above 20).

struct Params {
    n: u32, // rows * nv
    nv: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> a: array<f32>;
@group(0) @binding(2) var<storage, read> dt_bias: array<f32>;
@group(0) @binding(3) var<storage, read> neg_a: array<f32>;
@group(0) @binding(4) var<storage, read_write> b_to_beta: array<f32>;
@group(0) @binding(5) var<storage, read_write> g: array<f32>;

fn softplus(x: f32) -> f32 {
    if (x > 20.0) {
        return x;
    }
    // log1p(e^-|x|), with its series where the sum 1 + y would round away y.
    let y = exp(-abs(x));
    var l = log(1.0 + y);
    if (y < 1e-4) {
        l = y * (1.0 - 0.5 * y);
    }
    return max(x, 0.0) + l;
}

@compute @workgroup_size(256)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * 256u;
    if (i >= p.n) {
        return;
    }
    let h = i % p.nv;
    b_to_beta[i] = 1.0 / (1.0 + exp(-b_to_beta[i]));
    g[i] = neg_a[h] * softplus(a[i] + dt_bias[h]);
}
