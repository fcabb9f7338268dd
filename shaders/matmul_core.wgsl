// The GEMM shared by matmul.wgsl (f32 weights) and matmul_f16.wgsl (f16 weights), which are
// prepended to it and define binding 2 (`b`), `load_b` and `load_b4`.
// C[m, n] = A[m, k] · B[n, k]ᵀ (+ bias[n]): the linear layer with weights stored [out, in].
//
// `main` and `main_vec4`: 64 x 64 output tiles per workgroup of 16 x 16 threads, 4 x 4 outputs
// per thread, K in slices of 16 staged in workgroup memory. `main_vec4` (K a multiple of 4)
// stages one vec4 of each operand per thread; tiles inside the matrix load without masks, and
// only edge tiles and the last partial slice mask their loads. `main` masks every scalar load,
// so any m, n, k work. `thin` is for m <= 8 rows (a few query tokens): 8 output columns per
// workgroup, 32 lanes splitting K, then a sum across the lanes (`run_sum`, reduce_*.wgsl,
// appended last).
//
// A weight too large for one binding comes in blocks of output rows, one dispatch each: this
// block's n columns go to columns col0.. of C, whose rows are ldc long.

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
@group(0) @binding(1) var<storage, read> a: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> bias: array<f32>;
@group(0) @binding(4) var<storage, read_write> c: array<f32>;

const TILE: u32 = 64u;
const KT: u32 = 16u;

var<workgroup> a_tile: array<f32, 1024>; // [KT][TILE]
var<workgroup> b_tile: array<f32, 1024>; // [KT][TILE]

fn load_a(i: u32) -> f32 {
    return a[i >> 2u][i & 3u];
}

fn store(r: u32, col: u32, acc: f32) {
    var v = acc;
    if (p.has_bias != 0u) {
        v += bias[p.col0 + col];
    }
    c[r * p.ldc + p.col0 + col] = v;
}

// Slice k0 of both tiles, scalar loads, each masked.
fn stage_scalar(row0: u32, col0: u32, k0: u32, tid: u32) {
    // 256 threads stage 64 x 16 values of each operand: 4 apiece.
    for (var s = 0u; s < 4u; s++) {
        let e = tid + s * 256u;
        let r = e / KT;
        let kk = e % KT;
        let gk = k0 + kk;
        var av = 0.0;
        if (row0 + r < p.m && gk < p.k) {
            av = load_a((row0 + r) * p.k + gk);
        }
        a_tile[kk * TILE + r] = av;
        var bv = 0.0;
        if (col0 + r < p.n && gk < p.k) {
            bv = load_b((col0 + r) * p.k + gk);
        }
        b_tile[kk * TILE + r] = bv;
    }
}

// Slice k0 of both tiles, one vec4 of 4 consecutive k per thread and operand (K % 4 == 0, so a
// vec4 never straddles two rows); `inside` when the whole slice lies in the matrix.
fn stage_vec4(row0: u32, col0: u32, k0: u32, tid: u32, inside: bool) {
    let r = tid / 4u;
    let q = (tid % 4u) * 4u;
    let gk = k0 + q;
    var av = vec4<f32>(0.0);
    var bv = vec4<f32>(0.0);
    if (inside || (row0 + r < p.m && gk < p.k)) {
        av = a[((row0 + r) * p.k + gk) >> 2u];
    }
    if (inside || (col0 + r < p.n && gk < p.k)) {
        bv = load_b4(((col0 + r) * p.k + gk) >> 2u);
    }
    for (var j = 0u; j < 4u; j++) {
        a_tile[(q + j) * TILE + r] = av[j];
        b_tile[(q + j) * TILE + r] = bv[j];
    }
}

fn gemm(wg: vec3<u32>, lid: vec3<u32>, vec4_loads: bool) {
    let row0 = wg.y * TILE;
    let col0 = wg.x * TILE;
    let tid = lid.y * 16u + lid.x;
    let interior = row0 + TILE <= p.m && col0 + TILE <= p.n;
    var acc: array<f32, 16>;
    for (var i = 0u; i < 16u; i++) {
        acc[i] = 0.0;
    }
    for (var k0 = 0u; k0 < p.k; k0 += KT) {
        if (vec4_loads) {
            stage_vec4(row0, col0, k0, tid, interior && k0 + KT <= p.k);
        } else {
            stage_scalar(row0, col0, k0, tid);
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
            if (interior || (r < p.m && col < p.n)) {
                store(r, col, acc[i * 4u + j]);
            }
        }
    }
}

@compute @workgroup_size(16, 16)
fn main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    gemm(wg, lid, false);
}

@compute @workgroup_size(16, 16)
fn main_vec4(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    gemm(wg, lid, true);
}

const THIN_ROWS: u32 = 8u;
const LANES: u32 = 32u;
const RED: u32 = 256u;

@compute @workgroup_size(32, 8)
fn thin(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(local_invocation_id) lid: vec3<u32>,
    lanes: Lanes,
) {
    let lane = lid.x;
    let col = (wg.x + wg.y * 65535u) * 8u + lid.y;
    var acc: array<f32, 8>;
    for (var r = 0u; r < THIN_ROWS; r++) {
        acc[r] = 0.0;
    }
    if (col < p.n) {
        // Consecutive lanes read consecutive k of one weight row.
        for (var kk = lane; kk < p.k; kk += LANES) {
            let bv = load_b(col * p.k + kk);
            for (var r = 0u; r < THIN_ROWS; r++) {
                if (r < p.m) {
                    acc[r] = fma(load_a(r * p.k + kk), bv, acc[r]);
                }
            }
        }
    }
    // A column's 32 lanes are one run of consecutive invocations; lane r writes row r.
    for (var r = 0u; r < min(p.m, THIN_ROWS); r++) {
        let total = run_sum(lanes, acc[r], LANES);
        if (lane == r && col < p.n) {
            store(r, col, total);
        }
    }
}
