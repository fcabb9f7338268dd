// The gated delta rule of Gated DeltaNet, token by token, for every (sequence, value head):
// S <- e^g S; delta = beta (v - Sᵀ k); S <- S + k deltaᵀ; o = Sᵀ q. One workgroup per
// (sequence, head), one thread per value feature j, which owns column j of S (dk <= 256) and
// needs no synchronisation with the others. q and k are read from the conv output `mixed`
// [B, T, conv_dim] already L2-normed (q scaled); g and beta are [B, T, nv].
//
// `prefill` runs T tokens from a zero state and writes the outputs and the final state;
// `read_step` lets each of M tokens take one step from the given state, alone, leaving it unchanged.

struct Params {
    seq: u32,
    conv_dim: u32,
    key_dim: u32,
    nv: u32,
    group: u32, // value heads per key head
    dk: u32,
    dv: u32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> mixed: array<f32>;
@group(0) @binding(2) var<storage, read> g: array<f32>;
@group(0) @binding(3) var<storage, read> beta: array<f32>;
@group(0) @binding(4) var<storage, read_write> state: array<f32>; // [B, nv, dk, dv]
@group(0) @binding(5) var<storage, read_write> out: array<f32>;   // [B, T, nv, dv]

fn q_at(row: u32, kh: u32, i: u32) -> f32 {
    return mixed[row * p.conv_dim + kh * p.dk + i];
}

fn k_at(row: u32, kh: u32, i: u32) -> f32 {
    return mixed[row * p.conv_dim + p.key_dim + kh * p.dk + i];
}

fn v_at(row: u32, h: u32, j: u32) -> f32 {
    return mixed[row * p.conv_dim + 2u * p.key_dim + h * p.dv + j];
}

@compute @workgroup_size(128)
fn prefill(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) j: u32) {
    let b = wg.x / p.nv;
    let h = wg.x % p.nv;
    let kh = h / p.group;
    if (j >= p.dv) {
        return;
    }
    var s: array<f32, 256>;
    for (var i = 0u; i < p.dk; i++) {
        s[i] = 0.0;
    }
    for (var t = 0u; t < p.seq; t++) {
        let row = b * p.seq + t;
        let decay = exp(g[row * p.nv + h]);
        var kv = 0.0;
        for (var i = 0u; i < p.dk; i++) {
            s[i] *= decay;
            kv = fma(s[i], k_at(row, kh, i), kv);
        }
        let delta = beta[row * p.nv + h] * (v_at(row, h, j) - kv);
        var o = 0.0;
        for (var i = 0u; i < p.dk; i++) {
            s[i] = fma(k_at(row, kh, i), delta, s[i]);
            o = fma(s[i], q_at(row, kh, i), o);
        }
        out[(row * p.nv + h) * p.dv + j] = o;
    }
    let sb = ((b * p.nv + h) * p.dk) * p.dv;
    for (var i = 0u; i < p.dk; i++) {
        state[sb + i * p.dv + j] = s[i];
    }
}

// o_m = e^g S^T q + delta (k . q), delta = beta (v - e^g S^T k), per token m of `mixed`
// (here [M, conv_dim], seq = M) against the one state of each head.
@compute @workgroup_size(128)
fn read_step(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) j: u32) {
    let h = wg.x;
    let m = wg.y + wg.z * 65535u;
    let kh = h / p.group;
    if (j >= p.dv || m >= p.seq) {
        return;
    }
    let e = exp(g[m * p.nv + h]);
    var sq = 0.0;
    var sk = 0.0;
    var kq = 0.0;
    let sb = h * p.dk * p.dv;
    for (var i = 0u; i < p.dk; i++) {
        let sij = state[sb + i * p.dv + j];
        sq = fma(sij, q_at(m, kh, i), sq);
        sk = fma(sij, k_at(m, kh, i), sk);
        kq = fma(k_at(m, kh, i), q_at(m, kh, i), kq);
    }
    let delta = beta[m * p.nv + h] * (v_at(m, h, j) - e * sk);
    out[(m * p.nv + h) * p.dv + j] = e * sq + delta * kq;
}
