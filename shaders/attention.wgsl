// Grouped-query attention with a key mask, causal or over all keys, in one pass over the keys
// with an online softmax and no score matrix in memory. A workgroup of 64 threads takes a block of BQ
// consecutive query tokens of one sequence and one head, so that each key and value it loads
// serves BQ queries (attention_read.wgsl, one query per workgroup, loads them once per query).
// q, out: [B*T, heads, D]; k, v: [B*S, kv_heads, D]; key_valid: [B*S] (1 = valid). A query sees
// the keys of its own sequence: s <= t when causal (then S = T), all S otherwise. D <= 256.
//
// Per block of BK keys: the scores Q Kᵀ (K staged in slices of DC features), masked; each query
// row's running max and sum updated by one thread per row; then P V into each thread's outputs
// (BQ rows x up to 4 features), rescaled by the row's correction.

struct Params {
    seq: u32,
    heads: u32,
    kv_heads: u32,
    head_dim: u32,
    scale: f32,
    tokens: u32,
    keys: u32,
    causal: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> q: array<f32>;
@group(0) @binding(2) var<storage, read> k: array<f32>;
@group(0) @binding(3) var<storage, read> v: array<f32>;
@group(0) @binding(4) var<storage, read> key_valid: array<u32>;
@group(0) @binding(5) var<storage, read_write> out: array<f32>;

const BQ: u32 = 8u;
const BK: u32 = 32u;
const DC: u32 = 32u;
// K slices are stored one key per row of DC + 1, so that the 32 keys of a row of threads fall
// into different banks.
const KS_ROW: u32 = 33u;
const MAX_D: u32 = 256u;
const NEG_INF: f32 = -3.0e38;

var<workgroup> qs: array<f32, 2048>; // [BQ][MAX_D]
var<workgroup> ks: array<f32, 1056>; // [BK][KS_ROW]
var<workgroup> ps: array<f32, 256>; // [BQ][BK]: scores, then probabilities
var<workgroup> row_max: array<f32, 8>;
var<workgroup> row_sum: array<f32, 8>;
var<workgroup> row_corr: array<f32, 8>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let per_seq = (p.seq + BQ - 1u) / BQ;
    let blk = wg.x + wg.z * 65535u;
    if (blk >= p.tokens / p.seq * per_seq) {
        return;
    }
    let h = wg.y;
    let hk = h / (p.heads / p.kv_heads);
    let d = p.head_dim;
    let first = blk / per_seq * p.seq;
    let first_key = blk / per_seq * p.keys;
    let t0 = blk % per_seq * BQ;
    let rows = min(BQ, p.seq - t0);
    var last = p.keys - 1u;
    if (p.causal != 0u) {
        last = t0 + rows - 1u;
    }
    for (var i = lid; i < BQ * d; i += 64u) {
        let r = i / d;
        let f = i % d;
        var x = 0.0;
        if (r < rows) {
            x = q[((first + t0 + r) * p.heads + h) * d + f];
        }
        qs[r * MAX_D + f] = x;
    }
    if (lid < BQ) {
        row_max[lid] = NEG_INF;
        row_sum[lid] = 0.0;
    }
    var acc: array<f32, 32>; // [BQ][4]: feature lid + e * 64 of row r at r * 4 + e
    for (var i = 0u; i < 32u; i++) {
        acc[i] = 0.0;
    }
    workgroupBarrier();
    for (var k0 = 0u; k0 <= last; k0 += BK) {
        // Scores: entry e = lid + s * 64 is row e / BK, key k0 + e % BK.
        var sc: array<f32, 4>;
        for (var s = 0u; s < 4u; s++) {
            sc[s] = 0.0;
        }
        for (var dc = 0u; dc < d; dc += DC) {
            for (var i = lid; i < BK * DC; i += 64u) {
                let j = i / DC;
                let f = dc + i % DC;
                var x = 0.0;
                if (k0 + j <= last && f < d) {
                    x = k[((first_key + k0 + j) * p.kv_heads + hk) * d + f];
                }
                ks[j * KS_ROW + i % DC] = x;
            }
            workgroupBarrier();
            let width = min(DC, d - dc);
            for (var s = 0u; s < 4u; s++) {
                let e = lid + s * 64u;
                let qrow = e / BK * MAX_D + dc;
                let krow = e % BK * KS_ROW;
                var dot = sc[s];
                for (var f = 0u; f < width; f++) {
                    dot = fma(qs[qrow + f], ks[krow + f], dot);
                }
                sc[s] = dot;
            }
            workgroupBarrier();
        }
        for (var s = 0u; s < 4u; s++) {
            let e = lid + s * 64u;
            let r = e / BK;
            let key = k0 + e % BK;
            var score = NEG_INF;
            let seen = key <= last && (p.causal == 0u || key <= t0 + r);
            if (r < rows && seen && key_valid[first_key + key] != 0u) {
                score = sc[s] * p.scale;
            }
            ps[e] = score;
        }
        workgroupBarrier();
        if (lid < BQ) {
            let base = lid * BK;
            let old = row_max[lid];
            var m = old;
            for (var j = 0u; j < BK; j++) {
                m = max(m, ps[base + j]);
            }
            var corr = 1.0;
            if (old > NEG_INF) {
                corr = exp(old - m);
            }
            var sum = 0.0;
            for (var j = 0u; j < BK; j++) {
                var pr = 0.0;
                if (ps[base + j] > NEG_INF) {
                    pr = exp(ps[base + j] - m);
                }
                ps[base + j] = pr;
                sum += pr;
            }
            row_max[lid] = m;
            row_sum[lid] = row_sum[lid] * corr + sum;
            row_corr[lid] = corr;
        }
        workgroupBarrier();
        let keys = min(BK, last + 1u - k0);
        for (var e = 0u; e < 4u; e++) {
            let f = lid + e * 64u;
            if (f < d) {
                var a: array<f32, 8>;
                for (var r = 0u; r < BQ; r++) {
                    a[r] = acc[r * 4u + e] * row_corr[r];
                }
                for (var j = 0u; j < keys; j++) {
                    let x = v[((first_key + k0 + j) * p.kv_heads + hk) * d + f];
                    for (var r = 0u; r < BQ; r++) {
                        a[r] = fma(ps[r * BK + j], x, a[r]);
                    }
                }
                for (var r = 0u; r < BQ; r++) {
                    acc[r * 4u + e] = a[r];
                }
            }
        }
        workgroupBarrier();
    }
    for (var r = 0u; r < rows; r++) {
        let sum = row_sum[r];
        for (var e = 0u; e < 4u; e++) {
            let f = lid + e * 64u;
            if (f < d) {
                var o = 0.0;
                if (sum > 0.0) {
                    o = acc[r * 4u + e] / sum;
                }
                out[((first + t0 + r) * p.heads + h) * d + f] = o;
            }
        }
    }
}
