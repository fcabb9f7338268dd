// Query reading (reduce_*.wgsl is appended): each of M query tokens attends to the T cached
// context keys and to its own key, never to other queries; key index T stands for the query's
// own key. q, out: [M, heads, D]; k, v: [M, kv_heads, D] (the queries' own); ctx_k, ctx_v:
// [T, kv_heads, D].
//
// One workgroup of 64 threads per (query, head), one pass over the keys, no score matrix in
// memory: each block of 64 keys is scored one key per thread, its max and sum reduced across
// the workgroup (`run_max`, `run_sum`), and the running max and sum rescaled per block; each
// thread accumulates up to 4 of the head's output features (head_dim <= 256).

struct Params {
    context: u32,
    heads: u32,
    kv_heads: u32,
    head_dim: u32,
    scale: f32,
    queries: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> q: array<f32>;
@group(0) @binding(2) var<storage, read> k: array<f32>;
@group(0) @binding(3) var<storage, read> v: array<f32>;
@group(0) @binding(4) var<storage, read> ctx_k: array<f32>;
@group(0) @binding(5) var<storage, read> ctx_v: array<f32>;
@group(0) @binding(6) var<storage, read_write> out: array<f32>;

const RED: u32 = 64u;
const NEG_INF: f32 = -3.0e38;

var<workgroup> qs: array<f32, 256>;
var<workgroup> probs: array<f32, 64>;

fn key_at(token: u32, hk: u32, j: u32, i: u32) -> f32 {
    if (j < p.context) {
        return ctx_k[(j * p.kv_heads + hk) * p.head_dim + i];
    }
    return k[(token * p.kv_heads + hk) * p.head_dim + i];
}

fn value_at(token: u32, hk: u32, j: u32, f: u32) -> f32 {
    if (j < p.context) {
        return ctx_v[(j * p.kv_heads + hk) * p.head_dim + f];
    }
    return v[(token * p.kv_heads + hk) * p.head_dim + f];
}

@compute @workgroup_size(RED)
fn main(@builtin(workgroup_id) wg: vec3<u32>, lanes: Lanes) {
    let token = wg.x + wg.z * 65535u;
    let h = wg.y;
    if (token >= p.queries) {
        return;
    }
    let hk = h / (p.heads / p.kv_heads);
    let lid = lanes.lid;
    let d = p.head_dim;
    let q_base = (token * p.heads + h) * d;
    let last = p.context;
    for (var i = lid; i < d; i += RED) {
        qs[i] = q[q_base + i];
    }
    // Every thread keeps the same running max and sum (from the workgroup reductions).
    var run_m = NEG_INF;
    var run_s = 0.0;
    var acc: array<f32, 4>;
    for (var e = 0u; e < 4u; e++) {
        acc[e] = 0.0;
    }
    workgroupBarrier();
    for (var k0 = 0u; k0 <= last; k0 += RED) {
        let j = k0 + lid;
        var score = NEG_INF;
        if (j <= last) {
            var dot = 0.0;
            for (var i = 0u; i < d; i++) {
                dot = fma(qs[i], key_at(token, hk, j, i), dot);
            }
            score = dot * p.scale;
        }
        let m = max(run_m, run_max(lanes, score, RED));
        var corr = 1.0;
        if (run_m > NEG_INF) {
            corr = exp(run_m - m);
        }
        var pr = 0.0;
        if (score > NEG_INF) {
            pr = exp(score - m);
        }
        run_s = run_s * corr + run_sum(lanes, pr, RED);
        run_m = m;
        probs[lid] = pr;
        workgroupBarrier();
        for (var e = 0u; e < 4u; e++) {
            let f = lid + e * RED;
            if (f < d) {
                var a = acc[e] * corr;
                for (var i = 0u; i < RED; i++) {
                    let jj = k0 + i;
                    if (jj <= last) {
                        a = fma(probs[i], value_at(token, hk, jj, f), a);
                    }
                }
                acc[e] = a;
            }
        }
        workgroupBarrier();
    }
    for (var e = 0u; e < 4u; e++) {
        let f = lid + e * RED;
        if (f < d) {
            var o = 0.0;
            if (run_s > 0.0) {
                o = acc[e] / run_s;
            }
            out[q_base + f] = o;
        }
    }
}
