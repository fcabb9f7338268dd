// Query reading: each of M query tokens attends to the T cached context keys and to its own
// key, never to other queries, with the online softmax of attention.wgsl (key index T stands for
// the query's own key). q, out: [M, heads, D]; k, v: [M, kv_heads, D] (the queries' own);
// ctx_k, ctx_v: [T, kv_heads, D].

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

fn key(j: u32, m: u32, hk: u32, i: u32) -> f32 {
    if (j < p.context) {
        return ctx_k[(j * p.kv_heads + hk) * p.head_dim + i];
    }
    return k[(m * p.kv_heads + hk) * p.head_dim + i];
}

fn value(j: u32, m: u32, hk: u32, f: u32) -> f32 {
    if (j < p.context) {
        return ctx_v[(j * p.kv_heads + hk) * p.head_dim + f];
    }
    return v[(m * p.kv_heads + hk) * p.head_dim + f];
}

var<workgroup> qs: array<f32, 256>;
var<workgroup> probs: array<f32, 64>;
var<workgroup> block_scale: f32;
var<workgroup> run_max: f32;
var<workgroup> run_sum: f32;

const NEG_INF: f32 = -3.0e38;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let token = wg.x + wg.z * 65535u;
    let h = wg.y;
    if (token >= p.queries) {
        return;
    }
    let t = p.context; // the last key, the query's own
    let d = p.head_dim;
    let hk = h / (p.heads / p.kv_heads);
    let q_base = (token * p.heads + h) * d;
    for (var i = lid; i < d; i += 64u) {
        qs[i] = q[q_base + i];
    }
    if (lid == 0u) {
        run_max = NEG_INF;
        run_sum = 0.0;
    }
    var acc: array<f32, 4>;
    for (var e = 0u; e < 4u; e++) {
        acc[e] = 0.0;
    }
    workgroupBarrier();
    for (var k0 = 0u; k0 <= t; k0 += 64u) {
        let j = k0 + lid;
        var score = NEG_INF;
        if (j <= t) {
            var dot = 0.0;
            for (var i = 0u; i < d; i++) {
                dot = fma(qs[i], key(j, token, hk, i), dot);
            }
            score = dot * p.scale;
        }
        probs[lid] = score;
        workgroupBarrier();
        if (lid == 0u) {
            var m = run_max;
            for (var i = 0u; i < 64u; i++) {
                m = max(m, probs[i]);
            }
            var corr = 1.0;
            if (run_max > NEG_INF) {
                corr = exp(run_max - m);
            }
            var sum = run_sum * corr;
            for (var i = 0u; i < 64u; i++) {
                var pr = 0.0;
                if (probs[i] > NEG_INF) {
                    pr = exp(probs[i] - m);
                }
                probs[i] = pr;
                sum += pr;
            }
            run_max = m;
            run_sum = sum;
            block_scale = corr;
        }
        workgroupBarrier();
        let corr = block_scale;
        for (var e = 0u; e < 4u; e++) {
            let f = lid + e * 64u;
            if (f < d) {
                var a = acc[e] * corr;
                for (var i = 0u; i < 64u; i++) {
                    let jj = k0 + i;
                    if (jj <= t) {
                        a = fma(probs[i], value(jj, token, hk, f), a);
                    }
                }
                acc[e] = a;
            }
        }
        workgroupBarrier();
    }
    let sum = run_sum;
    for (var e = 0u; e < 4u; e++) {
        let f = lid + e * 64u;
        if (f < d) {
            var o = 0.0;
            if (sum > 0.0) {
                o = acc[e] / sum;
            }
            out[q_base + f] = o;
        }
    }
}
