// The GEMM shared by matmul.wgsl (f32 weights) and matmul_f16.wgsl (f16 weights), which are
// prepended to it and define binding 2 (`b`) and `load_b`.
// C[m, n] = A[m, k] · B[n, k]ᵀ (+ bias[n]): the linear layer with weights stored [out, in].
// 64 x 64 output tiles per workgroup of 16 x 16 threads, 4 x 4 outputs per thread, K in
// slices of 16 staged in workgroup memory; loads and stores outside the matrix are masked, so
// any m, n, k work. A weight too large for one binding comes in blocks of output rows, one
// dispatch each: this block's n columns go to columns col0.. of C, whose rows are ldc long.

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
@group(0) @binding(3) var<storage, read> bias: array<f32>;
@group(0) @binding(4) var<storage, read_write> c: array<f32>;

const TILE: u32 = 64u;
const KT: u32 = 16u;

var<workgroup> a_tile: array<f32, 1024>; // [KT][TILE]
var<workgroup> b_tile: array<f32, 1024>; // [KT][TILE]

@compute @workgroup_size(16, 16)
fn main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let row0 = wg.y * TILE;
    let col0 = wg.x * TILE;
    let tid = lid.y * 16u + lid.x;
    var acc: array<f32, 16>;
    for (var i = 0u; i < 16u; i++) {
        acc[i] = 0.0;
    }
    for (var k0 = 0u; k0 < p.k; k0 += KT) {
        // 256 threads stage 64 x 16 values of each operand: 4 apiece.
        for (var s = 0u; s < 4u; s++) {
            let e = tid + s * 256u;
            let r = e / KT;
            let kk = e % KT;
            let gk = k0 + kk;
            var av = 0.0;
            if (row0 + r < p.m && gk < p.k) {
                av = a[(row0 + r) * p.k + gk];
            }
            a_tile[kk * TILE + r] = av;
            var bv = 0.0;
            if (col0 + r < p.n && gk < p.k) {
                bv = load_b((col0 + r) * p.k + gk);
            }
            b_tile[kk * TILE + r] = bv;
        }
        workgroupBarrier();
        for (var kk = 0u; kk < KT; kk++) {
            var av: array<f32, 4>;
            var bv: array<f32, 4>;
            for (var i = 0u; i < 4u; i++) {
                av[i] = a_tile[kk * TILE + lid.y * 4u + i];
                bv[i] = b_tile[kk * TILE + lid.x * 4u + i];
            }
            for (var i = 0u; i < 4u; i++) {
                for (var j = 0u; j < 4u; j++) {
                    acc[i * 4u + j] = fma(av[i], bv[j], acc[i * 4u + j]);
                }
            }
        }
        workgroupBarrier();
    }
    for (var i = 0u; i < 4u; i++) {
        let r = row0 + lid.y * 4u + i;
        for (var j = 0u; j < 4u; j++) {
            let col = col0 + lid.x * 4u + j;
            if (r < p.m && col < p.n) {
                var v = acc[i * 4u + j];
                if (p.has_bias != 0u) {
                    v += bias[p.col0 + col];
                }
                c[r * p.ldc + p.col0 + col] = v;
            }
        }
    }
}
