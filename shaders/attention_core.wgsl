// The online-softmax attention of one query token (one workgroup of 64 threads), for
// attention_read.wgsl, which is prepended to it. It defines `p` (with
// `head_dim` and `scale`), `q`, `out`, and, for a query described by `c`, `key_ok(c, j)`,
// `key_at(c, j, i)` and `value_at(c, j, f)` over its keys j = 0 ..= last.
//
// One pass over the keys, no score matrix in memory: each block of 64 keys is scored one key per
// thread, its max and sum reduced across the workgroup (`run_max`, `run_sum` of reduce_*.wgsl,
// appended), and the running max and sum rescaled per block, so any number of keys fits the
// workgroup-memory limit; each thread accumulates up to 4 of the head's output features
// (head_dim <= 256).

var<workgroup> qs: array<f32, 256>;
var<workgroup> probs: array<f32, 64>;

const RED: u32 = 64u;
const NEG_INF: f32 = -3.0e38;

fn attend(lanes: Lanes, q_base: u32, last: u32, c: vec3<u32>) {
    let lid = lanes.lid;
    let d = p.head_dim;
    for (var i = lid; i < d; i += 64u) {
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
    for (var k0 = 0u; k0 <= last; k0 += 64u) {
        let j = k0 + lid;
        var score = NEG_INF;
        if (j <= last && key_ok(c, j)) {
            var dot = 0.0;
            for (var i = 0u; i < d; i++) {
                dot = fma(qs[i], key_at(c, j, i), dot);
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
            let f = lid + e * 64u;
            if (f < d) {
                var a = acc[e] * corr;
                for (var i = 0u; i < 64u; i++) {
                    let jj = k0 + i;
                    if (jj <= last) {
                        a = fma(probs[i], value_at(c, jj, f), a);
                    }
                }
                acc[e] = a;
            }
        }
        workgroupBarrier();
    }
    for (var e = 0u; e < 4u; e++) {
        let f = lid + e * 64u;
        if (f < d) {
            var o = 0.0;
            if (run_s > 0.0) {
                o = acc[e] / run_s;
            }
            out[q_base + f] = o;
        }
    }
}
