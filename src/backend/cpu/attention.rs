//! Grouped-query attention with a key padding mask, causal (the decoders) or over every key (the
//! encoders, and a probe reading patches), blocked over queries so that each block's scores and
//! weighted values are two GEMMs (not one query row at a time).

use multiversion::multiversion;
use rayon::prelude::*;

use super::activation::exp;
use super::matmul::{matmul, Mat};

/// Sizes of one attention call over a batch of sequences: `seq` queries and `keys` keys per
/// sequence.
#[derive(Clone, Copy, Debug)]
pub struct AttentionDims {
    pub batch: usize,
    pub seq: usize,
    pub keys: usize,
    pub heads: usize,
    pub kv_heads: usize,
    pub head_dim: usize,
    /// Query `t` sees keys `s <= t` only (then `keys == seq`).
    pub causal: bool,
}

impl AttentionDims {
    /// Self-attention of a decoder: each token sees itself and the tokens before it.
    pub fn causal(
        batch: usize,
        seq: usize,
        heads: usize,
        kv_heads: usize,
        head_dim: usize,
    ) -> Self {
        Self {
            causal: true,
            ..Self::full(batch, seq, seq, heads, kv_heads, head_dim)
        }
    }

    /// `seq` queries per sequence over all `keys` keys of that sequence.
    pub fn full(
        batch: usize,
        seq: usize,
        keys: usize,
        heads: usize,
        kv_heads: usize,
        head_dim: usize,
    ) -> Self {
        Self {
            batch,
            seq,
            keys,
            heads,
            kv_heads,
            head_dim,
            causal: false,
        }
    }
}

/// Queries per block: scores of one block are `QUERY_BLOCK x seq` floats.
const QUERY_BLOCK: usize = 64;

/// `out[b, t, h] = softmax(scale * q[b, t, h] · k[b, s, h']ᵀ) v[b, s, h']` over keys with
/// `key_valid[b, s]` (and `s <= t` when causal), where `h' = h / (heads / kv_heads)`. Layouts
/// are token-major: `q, out: [B*T, heads, D]`, `k, v: [B*S, kv_heads, D]` (`S = keys`),
/// `key_valid: [B*S]`. A query with no valid key gets zeros.
pub fn attention(
    q: &[f32],
    k: &[f32],
    v: &[f32],
    key_valid: Option<&[bool]>,
    dims: AttentionDims,
    scale: f32,
    out: &mut [f32],
) {
    let AttentionDims {
        batch,
        seq,
        keys: key_len,
        heads,
        kv_heads,
        head_dim: d,
        causal,
    } = dims;
    // The callers build the dims from shapes they checked; these would be a bug here.
    assert!(
        key_len > 0 && (!causal || key_len == seq),
        "attention: {key_len} keys for {seq} queries (causal: {causal})"
    );
    let group = heads / kv_heads;
    let blocks = seq.div_ceil(QUERY_BLOCK);
    let (q_rs, kv_rs) = (heads * d, kv_heads * d);
    let tasks: Vec<(usize, usize, usize)> = (0..batch)
        .flat_map(|b| (0..heads).flat_map(move |h| (0..blocks).map(move |blk| (b, h, blk))))
        .collect();
    let results: Vec<Vec<f32>> = tasks
        .par_iter()
        .map(|&(b, h, blk)| {
            let t0 = blk * QUERY_BLOCK;
            let rows = QUERY_BLOCK.min(seq - t0);
            // Causal: no query of the block sees past its last row.
            let keys = if causal { t0 + rows } else { key_len };
            let qoff = (b * seq + t0) * q_rs + h * d;
            let kvoff = b * key_len * kv_rs + (h / group) * d;
            let mut scores = vec![0.0f32; rows * keys];
            let kt = Mat {
                data: &k[kvoff..],
                rs: 1,
                cs: kv_rs,
            };
            matmul(
                rows,
                keys,
                d,
                Mat {
                    data: &q[qoff..],
                    rs: q_rs,
                    cs: 1,
                },
                kt,
                &mut scores,
                keys,
                false,
                false,
            );
            let valid = key_valid.map(|m| &m[b * key_len..(b + 1) * key_len]);
            for (i, row) in scores.chunks_exact_mut(keys).enumerate() {
                let last = if causal { t0 + i } else { keys - 1 };
                softmax_row(row, last, valid, scale);
            }
            let mut o = vec![0.0f32; rows * d];
            let vm = Mat {
                data: &v[kvoff..],
                rs: kv_rs,
                cs: 1,
            };
            matmul(
                rows,
                d,
                keys,
                Mat::rows(&scores, keys),
                vm,
                &mut o,
                d,
                false,
                false,
            );
            o
        })
        .collect();
    for (&(b, h, blk), o) in tasks.iter().zip(results) {
        let t0 = blk * QUERY_BLOCK;
        for (i, row) in o.chunks_exact(d).enumerate() {
            let off = (b * seq + t0 + i) * q_rs + h * d;
            out[off..off + d].copy_from_slice(row);
        }
    }
}

/// Softmax of `scale * row` over the keys query `t` may see (`s <= t`, valid); zeros when none.
#[multiversion(targets = "simd")]
fn softmax_row(row: &mut [f32], t: usize, valid: Option<&[bool]>, scale: f32) {
    let (seen, future) = row.split_at_mut((t + 1).min(row.len()));
    future.fill(0.0);
    match valid {
        Some(mask) => seen.iter_mut().zip(mask).for_each(|(x, &ok)| {
            *x = if ok { *x * scale } else { f32::NEG_INFINITY };
        }),
        None => seen.iter_mut().for_each(|x| *x *= scale),
    }
    let max = max_of(seen);
    if max == f32::NEG_INFINITY {
        seen.fill(0.0);
        return;
    }
    let inv = 1.0 / exp_sum(seen, max);
    seen.iter_mut().for_each(|x| *x *= inv);
}

/// Partial maxima and sums of the reductions below: one running value would be a chain of
/// dependent operations, which no compiler may reorder into vector lanes by itself.
const LANES: usize = 8;

/// The largest element of `x`; `-inf` when empty.
#[inline(always)]
fn max_of(x: &[f32]) -> f32 {
    let mut m = [f32::NEG_INFINITY; LANES];
    let mut chunks = x.chunks_exact(LANES);
    for c in &mut chunks {
        for l in 0..LANES {
            // A select, where `f32::max`'s NaN rule keeps the loop scalar; NaNs are skipped alike.
            m[l] = if c[l] > m[l] { c[l] } else { m[l] };
        }
    }
    chunks
        .remainder()
        .iter()
        .chain(&m)
        .fold(f32::NEG_INFINITY, |a, &b| a.max(b))
}

/// `x = e^(x - max)` in place; returns the sum of the new `x`. Two passes: the loop of `exp`
/// alone is what the compiler vectorises.
#[inline(always)]
fn exp_sum(x: &mut [f32], max: f32) -> f32 {
    x.iter_mut().for_each(|v| *v = exp(*v - max));
    let mut s = [0.0f32; LANES];
    let mut chunks = x.chunks_exact(LANES);
    for c in &mut chunks {
        for l in 0..LANES {
            s[l] += c[l];
        }
    }
    s.iter().sum::<f32>() + chunks.remainder().iter().sum::<f32>()
}

/// Sizes of a query read: `queries` tokens, each reading `context` cached keys alone.
#[derive(Clone, Copy, Debug)]
pub struct ReadDims {
    pub queries: usize,
    pub context: usize,
    pub heads: usize,
    pub kv_heads: usize,
    pub head_dim: usize,
}

/// Each query attends to the `context` cached keys and to its own key, never to other queries:
/// `out[i, h] = softmax(scale * [q_i · K_ctx, q_i · k_i]) [V_ctx; v_i]`. Layouts: `q, out:
/// [M, heads, D]`, `k, v: [M, kv_heads, D]`, `ctx_k, ctx_v: [T, kv_heads, D]`.
#[allow(clippy::too_many_arguments)]
pub fn attention_read(
    q: &[f32],
    k: &[f32],
    v: &[f32],
    ctx_k: &[f32],
    ctx_v: &[f32],
    dims: ReadDims,
    scale: f32,
    out: &mut [f32],
) {
    let ReadDims {
        queries,
        context: t,
        heads,
        kv_heads,
        head_dim: d,
    } = dims;
    let group = heads / kv_heads;
    let (q_rs, kv_rs) = (heads * d, kv_heads * d);
    let blocks = queries.div_ceil(QUERY_BLOCK);
    let tasks: Vec<(usize, usize)> = (0..heads)
        .flat_map(|h| (0..blocks).map(move |b| (h, b)))
        .collect();
    let results: Vec<Vec<f32>> = tasks
        .par_iter()
        .map(|&(h, blk)| {
            let i0 = blk * QUERY_BLOCK;
            let rows = QUERY_BLOCK.min(queries - i0);
            let hk = (h / group) * d;
            let qm = Mat {
                data: &q[i0 * q_rs + h * d..],
                rs: q_rs,
                cs: 1,
            };
            let mut scores = vec![0.0f32; rows * t];
            if t > 0 {
                matmul(
                    rows,
                    t,
                    d,
                    qm,
                    Mat {
                        data: &ctx_k[hk..],
                        rs: 1,
                        cs: kv_rs,
                    },
                    &mut scores,
                    t,
                    false,
                    false,
                );
            }
            let mut o = vec![0.0f32; rows * d];
            let mut own = vec![0.0f32; rows];
            for i in 0..rows {
                let row = &mut scores[i * t..(i + 1) * t];
                let qi = &q[(i0 + i) * q_rs + h * d..][..d];
                let ki = &k[(i0 + i) * kv_rs + hk..][..d];
                let self_score = qi.iter().zip(ki).map(|(a, b)| a * b).sum::<f32>();
                own[i] = softmax_with_own(row, self_score, scale);
            }
            if t > 0 {
                let vm = Mat {
                    data: &ctx_v[hk..],
                    rs: kv_rs,
                    cs: 1,
                };
                matmul(
                    rows,
                    d,
                    t,
                    Mat::rows(&scores, t),
                    vm,
                    &mut o,
                    d,
                    false,
                    false,
                );
            }
            for (i, orow) in o.chunks_exact_mut(d).enumerate() {
                let vi = &v[(i0 + i) * kv_rs + hk..][..d];
                orow.iter_mut().zip(vi).for_each(|(a, b)| *a += own[i] * b);
            }
            o
        })
        .collect();
    for (&(h, blk), o) in tasks.iter().zip(results) {
        for (i, row) in o.chunks_exact(d).enumerate() {
            let off = (blk * QUERY_BLOCK + i) * q_rs + h * d;
            out[off..off + d].copy_from_slice(row);
        }
    }
}

/// Softmax of `scale * [row, own]` in place over `row`; returns the weight of `own`.
#[multiversion(targets = "simd")]
fn softmax_with_own(row: &mut [f32], own: f32, scale: f32) -> f32 {
    row.iter_mut().for_each(|x| *x *= scale);
    let own = own * scale;
    let max = max_of(row).max(own);
    let own = exp(own - max);
    let inv = 1.0 / (exp_sum(row, max) + own);
    row.iter_mut().for_each(|x| *x *= inv);
    own * inv
}
