// C[m, n] = A[m, k] · B[n, k]ᵀ (+ bias[n]) on the adapter's matrix units (Vulkan's
// VK_KHR_cooperative_matrix: tensor cores on NVIDIA): f16 operands, f32 accumulation. For f16
// weights on adapters with 16 x 16 x 16 f16 -> f32 tiles and subgroups of exactly 32.
//
// A workgroup of 4 subgroups computes a 64 x 64 output tile: subgroup s the 16 rows 16s.., as
// four 16 x 16 accumulators. K goes in slices of 16: both operands are staged in workgroup
// memory as f16, masked at the edges (so any m, n, k work), then loaded as matrix tiles. The
// result goes through workgroup memory so that edges, the bias and the block offset (as in
// matmul_core.wgsl) are applied per element.
enable f16;
enable wgpu_cooperative_matrix;

struct Params {
    m: u32,
    n: u32,
    k: u32,
    has_bias: u32,
    ldc: u32,
    col0: u32,
    pad0: u32,
    pad1: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
@group(0) @binding(1) var<storage, read> a: array<f32>;
@group(0) @binding(2) var<storage, read> b: array<f16>;
@group(0) @binding(3) var<storage, read> bias: array<f32>;
@group(0) @binding(4) var<storage, read_write> c: array<f32>;

const BM: u32 = 64u;
const BN: u32 = 64u;
const BK: u32 = 16u;
const THREADS: u32 = 128u;

var<workgroup> a_s: array<f16, 1024>; // [BM][BK]
var<workgroup> b_s: array<f16, 1024>; // [BN][BK]: B's columns, each BK long
var<workgroup> c_s: array<f32, 4096>; // [BM][BN]

@compute @workgroup_size(128)
fn main(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(subgroup_id) sg: u32,
) {
    let row0 = wg.y * BM;
    let col0 = wg.x * BN;
    var c0 = coop_mat16x16<f32, C>();
    var c1 = coop_mat16x16<f32, C>();
    var c2 = coop_mat16x16<f32, C>();
    var c3 = coop_mat16x16<f32, C>();
    for (var k0 = 0u; k0 < p.k; k0 += BK) {
        for (var s = 0u; s < BM * BK / THREADS; s++) {
            let e = lid + s * THREADS;
            let r = e / BK;
            let gk = k0 + e % BK;
            var av = 0.0;
            if (row0 + r < p.m && gk < p.k) {
                av = a[(row0 + r) * p.k + gk];
            }
            a_s[e] = f16(av);
            var bv = f16(0.0);
            if (col0 + r < p.n && gk < p.k) {
                bv = b[(col0 + r) * p.k + gk];
            }
            b_s[e] = bv;
        }
        workgroupBarrier();
        // A row-major with stride BK; B(kk, j) = b_s[j * BK + kk], column-major with stride BK.
        let at = coopLoadT<coop_mat16x16<f16, A>>(&a_s[sg * 16u * BK], BK);
        c0 = coopMultiplyAdd(at, coopLoad<coop_mat16x16<f16, B>>(&b_s[0u], BK), c0);
        c1 = coopMultiplyAdd(at, coopLoad<coop_mat16x16<f16, B>>(&b_s[16u * BK], BK), c1);
        c2 = coopMultiplyAdd(at, coopLoad<coop_mat16x16<f16, B>>(&b_s[32u * BK], BK), c2);
        c3 = coopMultiplyAdd(at, coopLoad<coop_mat16x16<f16, B>>(&b_s[48u * BK], BK), c3);
        workgroupBarrier();
    }
    let base = sg * 16u * BN;
    coopStoreT(c0, &c_s[base], BN);
    coopStoreT(c1, &c_s[base + 16u], BN);
    coopStoreT(c2, &c_s[base + 32u], BN);
    coopStoreT(c3, &c_s[base + 48u], BN);
    workgroupBarrier();
    for (var s = 0u; s < BM * BN / THREADS; s++) {
        let e = lid + s * THREADS;
        let r = row0 + e / BN;
        let col = col0 + e % BN;
        if (r < p.m && col < p.n) {
            var v = c_s[e];
            if (p.has_bias != 0u) {
                v += bias[p.col0 + col];
            }
            c[r * p.ldc + p.col0 + col] = v;
        }
    }
}
