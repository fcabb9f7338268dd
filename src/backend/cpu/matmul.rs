//! Matrix products on the `gemm` crate: the linear layers over checkpoint weights (widened from
//! bf16/f16 one block of output rows at a time, so weights stay half-size in memory) and the
//! small strided products inside attention and the delta rule. At [`Precision::Bf16`] a linear
//! layer's input is rounded to bf16 as well, which gives the products of bf16 matrix units (exact
//! in f32) on the f32 GEMM: no bf16 kernel is built in yet, so this path is for accuracy, not
//! speed.

use gemm::Parallelism;
use rayon::prelude::*;

use crate::tensor::Weight;

/// A strided view of a row-major (or transposed) matrix.
#[derive(Clone, Copy)]
pub struct Mat<'a> {
    pub data: &'a [f32],
    /// Distance between consecutive rows and columns, in elements.
    pub rs: usize,
    pub cs: usize,
}

impl<'a> Mat<'a> {
    /// A row-major matrix with `cols` columns.
    pub fn rows(data: &'a [f32], cols: usize) -> Self {
        Self {
            data,
            rs: cols,
            cs: 1,
        }
    }

    /// The transpose of a row-major matrix with `cols` columns.
    pub fn transposed(data: &'a [f32], cols: usize) -> Self {
        Self {
            data,
            rs: 1,
            cs: cols,
        }
    }
}

/// How the CPU's linear layers multiply. Everything outside them stays f32 at either.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Precision {
    /// f32 activations by the weights as stored (half-precision ones widened exactly): the
    /// reference of every parity bound.
    #[default]
    F32,
    /// bf16 activations by bf16 weights (f32 ones rounded once, when the model is put at this
    /// precision), accumulated in f32.
    Bf16,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::Bf16 => "bf16",
        }
    }
}

/// Output rows of a half-precision weight widened per block: 2 MiB of f32 at width 1024.
const WIDEN_ROWS: usize = 512;
/// Elements widened per parallel task.
const WIDEN_TASK: usize = 1 << 15;
/// Below this many multiply-adds a product runs on the calling thread.
const PARALLEL_MIN_MACS: usize = 1 << 18;

/// `c[m, n] = a[m, k] · b[k, n]`, or `c += a · b` when `accumulate`. `c` is row-major with row
/// stride `c_rs`. Runs multi-threaded when `parallel` and the product is large.
#[allow(clippy::too_many_arguments)]
pub fn matmul(
    m: usize,
    n: usize,
    k: usize,
    a: Mat,
    b: Mat,
    c: &mut [f32],
    c_rs: usize,
    accumulate: bool,
    parallel: bool,
) {
    if m == 0 || n == 0 {
        return;
    }
    let extent =
        |rows: usize, cols: usize, rs: usize, cs: usize| (rows - 1) * rs + (cols - 1) * cs + 1;
    // The views are built by this crate from shapes it checked; a wrong extent is a bug here.
    assert!(
        k == 0 || a.data.len() >= extent(m, k, a.rs, a.cs),
        "matmul: lhs view out of bounds"
    );
    assert!(
        k == 0 || b.data.len() >= extent(k, n, b.rs, b.cs),
        "matmul: rhs view out of bounds"
    );
    assert!(
        c.len() >= extent(m, n, c_rs, 1),
        "matmul: dst view out of bounds"
    );
    if k == 0 {
        if !accumulate {
            for i in 0..m {
                c[i * c_rs..i * c_rs + n].fill(0.0);
            }
        }
        return;
    }
    let par = if parallel && m * n * k >= PARALLEL_MIN_MACS {
        Parallelism::Rayon(0)
    } else {
        Parallelism::None
    };
    // SAFETY: the three views were bounds-checked above against their strides and sizes.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            c_rs as isize,
            accumulate,
            a.data.as_ptr(),
            a.cs as isize,
            a.rs as isize,
            b.data.as_ptr(),
            b.cs as isize,
            b.rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            par,
        );
    }
}

/// `y[m, n] = x[m, k] · wᵀ (+ bias)`, with `w` a `[n, k]` checkpoint weight of any dtype.
pub fn linear(x: &[f32], m: usize, w: &Weight, bias: Option<&[f32]>, y: &mut [f32]) {
    let (n, k) = (w.shape[0], w.shape[1]);
    debug_assert_eq!(x.len(), m * k);
    debug_assert_eq!(y.len(), m * n);
    let rounded;
    let x = if w.bf16_products() {
        rounded = round_to_bf16(x);
        &rounded[..]
    } else {
        x
    };
    if let Some(wf) = w.as_f32() {
        weight_product(x, m, k, wf, n, n, y, 0);
    } else {
        let mut block = vec![0.0f32; WIDEN_ROWS.min(n) * k];
        for r0 in (0..n).step_by(WIDEN_ROWS) {
            let rows = WIDEN_ROWS.min(n - r0);
            let block = &mut block[..rows * k];
            block
                .par_chunks_mut(WIDEN_TASK)
                .enumerate()
                .for_each(|(i, part)| w.read_f32(r0 * k + i * WIDEN_TASK, part));
            weight_product(x, m, k, block, rows, n, y, r0);
        }
    }
    if let Some(b) = bias {
        for row in y.chunks_exact_mut(n) {
            for (v, bb) in row.iter_mut().zip(b) {
                *v += bb;
            }
        }
    }
}

/// Up to this many rows, a linear layer's product is taken as `w · xᵀ` and transposed into
/// place: on this project's 2-core AVX-512 machine 1.05 to 1.9 times faster than `x · wᵀ` from
/// 200 to 512 rows, 2.6 to 4.2 times at 4 to 64 (query reads), a wash from 784 rows on
/// (`cargo bench --bench linear`, docs/performance.md). The two orders round differently;
/// `tests/cpu_ops.rs` checks both against f64.
const TRANSPOSED_MAX_ROWS: usize = 512;
/// Output rows per task of the transposition.
const TRANSPOSE_ROWS: usize = 16;

/// `y[:, col0 .. col0 + rows] = x[m, k] · w[rows, k]ᵀ`, `y` row-major with `n` columns.
#[allow(clippy::too_many_arguments)]
fn weight_product(
    x: &[f32],
    m: usize,
    k: usize,
    w: &[f32],
    rows: usize,
    n: usize,
    y: &mut [f32],
    col0: usize,
) {
    if n == 0 || m == 0 {
        return;
    }
    if m > TRANSPOSED_MAX_ROWS {
        let (lhs, rhs) = (Mat::rows(x, k), Mat::transposed(w, k));
        return matmul(m, rows, k, lhs, rhs, &mut y[col0..], n, false, true);
    }
    let mut t = vec![0.0f32; rows * m];
    matmul(
        rows,
        m,
        k,
        Mat::rows(w, k),
        Mat::transposed(x, k),
        &mut t,
        m,
        false,
        true,
    );
    y.par_chunks_mut(TRANSPOSE_ROWS * n)
        .enumerate()
        .for_each(|(b, out)| {
            let j0 = b * TRANSPOSE_ROWS;
            for (jj, row) in out.chunks_mut(n).enumerate() {
                let j = j0 + jj;
                for (i, v) in row[col0..col0 + rows].iter_mut().enumerate() {
                    *v = t[i * m + j];
                }
            }
        });
}

/// `x` rounded to bf16 (to nearest even), kept as f32 values.
fn round_to_bf16(x: &[f32]) -> Vec<f32> {
    let mut out = vec![0.0f32; x.len()];
    out.par_chunks_mut(WIDEN_TASK)
        .zip(x.par_chunks(WIDEN_TASK))
        .for_each(|(o, i)| {
            for (o, &v) in o.iter_mut().zip(i) {
                *o = half::bf16::from_f32(v).to_f32();
            }
        });
    out
}
