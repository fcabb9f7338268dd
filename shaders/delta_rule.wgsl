// The gated delta rule of Gated DeltaNet for every (sequence, value head):
// S <- e^g S; delta = beta (v - Sᵀ k); S <- S + k deltaᵀ; o = Sᵀ q. q and k are read from the
// conv output `mixed` [B, T, conv_dim] already L2-normed (q scaled); g and beta are [B, T, nv].
//
// The prefill is the chunked form of cpu::delta_rule::chunked, in two passes over chunks of C
// tokens. `chunk_prepare` (one workgroup per chunk and head, all chunks at once) does what does
// not touch the state: the decayed pair products A (strictly lower, scaled by beta) and `intra`
// (lower with the diagonal), and the triangular solves (I + A) U = beta V, (I + A) W = beta e^cum K.
// `chunk_scan` (one workgroup per head and block of 8 value columns, chunk after chunk) carries
// the state: v_new = U - W S, o = e^cum Q S + intra v_new, S <- e^cum_last S + K_dᵀ v_new.
// Columns of S are independent, so splitting dv over workgroups is exact.
// `read_step` lets each of M tokens take one step from the given state, alone, leaving it unchanged.

struct Params {
    seq: u32,
    conv_dim: u32,
    key_dim: u32,
    nv: u32,
    group: u32, // value heads per key head
    dk: u32,
    dv: u32,
    chunks: u32,
}

const C: u32 = 64u; // tokens per chunk, as on the CPU
const JB: u32 = 8u; // value columns per scan workgroup
const LANES: u32 = 32u; // rows (or key features) per column in a scan workgroup

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> mixed: array<f32>;
@group(0) @binding(2) var<storage, read> g: array<f32>;
@group(0) @binding(3) var<storage, read> beta: array<f32>;
@group(0) @binding(4) var<storage, read_write> state: array<f32>; // [B, nv, dk, dv]
@group(0) @binding(5) var<storage, read_write> out: array<f32>;   // [B, T, nv, dv]
// Per (sequence, head, chunk): A then intra, [2, C, C].
@group(0) @binding(6) var<storage, read_write> pairs: array<f32>;
// Per (sequence, head, chunk): rows of U then W, [C, dv + dk].
@group(0) @binding(7) var<storage, read_write> uw: array<f32>;

fn q_at(row: u32, kh: u32, i: u32) -> f32 {
    return mixed[row * p.conv_dim + kh * p.dk + i];
}

fn k_at(row: u32, kh: u32, i: u32) -> f32 {
    return mixed[row * p.conv_dim + p.key_dim + kh * p.dk + i];
}

fn v_at(row: u32, h: u32, j: u32) -> f32 {
    return mixed[row * p.conv_dim + 2u * p.key_dim + h * p.dv + j];
}

var<workgroup> cum: array<f32, 64>;

// cum[i] = g summed over the chunk's tokens 0..=i, in the CPU's order; then a barrier.
fn chunk_cum(row0: u32, h: u32, c: u32, lid: u32) {
    if (lid < c) {
        var acc = 0.0;
        for (var i = 0u; i <= lid; i++) {
            acc += g[(row0 + i) * p.nv + h];
        }
        cum[lid] = acc;
    }
    workgroupBarrier();
}

@compute @workgroup_size(256)
fn chunk_prepare(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let chunk = wg.x;
    let bh = wg.y; // b * nv + h
    let b = bh / p.nv;
    let h = bh % p.nv;
    let kh = h / p.group;
    let t0 = chunk * C;
    let c = min(C, p.seq - t0);
    let row0 = b * p.seq + t0;
    chunk_cum(row0, h, c, lid);
    let pb = (bh * p.chunks + chunk) * 2u * C * C;
    for (var idx = lid; idx < C * C; idx += 256u) {
        let i = idx / C;
        let j = idx % C;
        var a = 0.0;
        var intra = 0.0;
        if (i < c && j <= i) {
            var kk = 0.0;
            var qk = 0.0;
            for (var d = 0u; d < p.dk; d++) {
                let kj = k_at(row0 + j, kh, d);
                kk = fma(k_at(row0 + i, kh, d), kj, kk);
                qk = fma(q_at(row0 + i, kh, d), kj, qk);
            }
            let decay = exp(cum[i] - cum[j]);
            intra = qk * decay;
            if (j < i) {
                a = beta[(row0 + i) * p.nv + h] * kk * decay;
            }
        }
        pairs[pb + idx] = a;
        pairs[pb + C * C + idx] = intra;
    }
    storageBarrier();
    workgroupBarrier();
    // Forward substitution, one thread per column of U (the first dv) or W.
    let width = p.dv + p.dk;
    let ub = (bh * p.chunks + chunk) * C * width;
    for (var col = lid; col < width; col += 256u) {
        var x: array<f32, 64>;
        for (var i = 0u; i < c; i++) {
            let bi = beta[(row0 + i) * p.nv + h];
            var r: f32;
            if (col < p.dv) {
                r = bi * v_at(row0 + i, h, col);
            } else {
                r = k_at(row0 + i, kh, col - p.dv) * (bi * exp(cum[i]));
            }
            for (var j = 0u; j < i; j++) {
                r -= pairs[pb + i * C + j] * x[j];
            }
            x[i] = r;
            uw[ub + i * width + col] = r;
        }
    }
}

var<workgroup> s: array<f32, 2048>; // [dk <= 256, JB]: the block's columns of S
var<workgroup> vnew: array<f32, 512>; // [C, JB]

@compute @workgroup_size(256)
fn chunk_scan(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let bh = wg.y;
    let b = bh / p.nv;
    let h = bh % p.nv;
    let kh = h / p.group;
    let jl = lid % JB;
    let lane = lid / JB;
    let j = wg.x * JB + jl;
    let live = j < p.dv;
    let width = p.dv + p.dk;
    for (var i = lane; i < p.dk; i += LANES) {
        s[i * JB + jl] = 0.0;
    }
    for (var chunk = 0u; chunk < p.chunks; chunk++) {
        let t0 = chunk * C;
        let c = min(C, p.seq - t0);
        let row0 = b * p.seq + t0;
        workgroupBarrier();
        chunk_cum(row0, h, c, lid);
        let ub = (bh * p.chunks + chunk) * C * width;
        let pb = (bh * p.chunks + chunk) * 2u * C * C + C * C;
        // v_new = U - W S
        for (var r = lane; r < c; r += LANES) {
            if (live) {
                var ws = 0.0;
                for (var i = 0u; i < p.dk; i++) {
                    ws = fma(uw[ub + r * width + p.dv + i], s[i * JB + jl], ws);
                }
                vnew[r * JB + jl] = uw[ub + r * width + j] - ws;
            }
        }
        workgroupBarrier();
        // o = e^cum Q S + intra v_new
        for (var r = lane; r < c; r += LANES) {
            if (live) {
                var qs = 0.0;
                for (var i = 0u; i < p.dk; i++) {
                    qs = fma(q_at(row0 + r, kh, i), s[i * JB + jl], qs);
                }
                var o = qs * exp(cum[r]);
                for (var q = 0u; q <= r; q++) {
                    o = fma(pairs[pb + r * C + q], vnew[q * JB + jl], o);
                }
                out[((row0 + r) * p.nv + h) * p.dv + j] = o;
            }
        }
        workgroupBarrier();
        // S <- e^cum_last S + sum_r (k_r e^(cum_last - cum_r)) v_new_r
        let last = cum[c - 1u];
        for (var i = lane; i < p.dk; i += LANES) {
            var acc = s[i * JB + jl] * exp(last);
            for (var r = 0u; r < c; r++) {
                acc = fma(k_at(row0 + r, kh, i) * exp(last - cum[r]), vnew[r * JB + jl], acc);
            }
            s[i * JB + jl] = acc;
        }
    }
    workgroupBarrier();
    if (live) {
        for (var i = lane; i < p.dk; i += LANES) {
            state[(bh * p.dk + i) * p.dv + j] = s[i * JB + jl];
        }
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
