// The online-softmax attention of one query token (one workgroup of 64 threads), shared by
// attention.wgsl and attention_read.wgsl, which are prepended to it. They define `p` (with
// `head_dim` and `scale`), `q`, `out`, and, for a query described by `c`, `key_ok(c, j)`,
// `key_at(c, j, i)` and `value_at(c, j, f)` over its keys j = 0 ..= last.
//
// Each block of 64 keys is scored one key per thread; the running max and sum are rescaled per
// block, so any number of keys fits the workgroup-memory limit; each thread accumulates up to 4
// of the head's output features (head_dim <= 256).

var<workgroup> qs: array<f32, 256>;
var<workgroup> probs: array<f32, 64>;
var<workgroup> block_scale: f32;
var<workgroup> run_max: f32;
var<workgroup> run_sum: f32;

const NEG_INF: f32 = -3.0e38;

fn attend(lid: u32, q_base: u32, last: u32, c: vec3<u32>) {
    let d = p.head_dim;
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
                    if (jj <= last) {
                        a = fma(probs[i], value_at(c, jj, f), a);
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
