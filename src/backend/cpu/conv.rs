//! Causal depthwise conv1d followed by SiLU, over token-major `[T, C]` activations.

use multiversion::multiversion;
use rayon::prelude::*;

use super::activation::silu_inplace;

/// Tokens per parallel task.
const TOKENS_PER_TASK: usize = 16;

/// `out[t, c] = silu(sum_j w[c, j] * x[t - (K - 1) + j, c])`, with zeros before the first token.
/// `weight` is `[C, K]` (PyTorch's `[C, 1, K]` without the group axis); `out` is `[T, C]`.
pub fn causal_conv1d_silu(
    x: &[f32],
    channels: usize,
    weight: &[f32],
    kernel: usize,
    out: &mut [f32],
) {
    // Tap-major weights let the inner loop run over contiguous channels.
    let mut taps = vec![0.0f32; kernel * channels];
    for c in 0..channels {
        for j in 0..kernel {
            taps[j * channels + c] = weight[c * kernel + j];
        }
    }
    out.par_chunks_mut(TOKENS_PER_TASK * channels)
        .enumerate()
        .for_each(|(task, block)| {
            for (i, o) in block.chunks_exact_mut(channels).enumerate() {
                let t = task * TOKENS_PER_TASK + i;
                o.fill(0.0);
                for j in 0..kernel {
                    let Some(src_t) = (t + j).checked_sub(kernel - 1) else {
                        continue;
                    };
                    let src = &x[src_t * channels..(src_t + 1) * channels];
                    multiply_add(o, src, &taps[j * channels..(j + 1) * channels]);
                }
                silu_inplace(o);
            }
        });
}

/// `o += a * b`, elementwise.
#[multiversion(targets = "simd")]
fn multiply_add(o: &mut [f32], a: &[f32], b: &[f32]) {
    for ((ov, &av), &bv) in o.iter_mut().zip(a).zip(b) {
        *ov += av * bv;
    }
}

/// The conv output of single tokens `x [M, C]`, each read alone after a context whose last
/// `K - 1` inputs are `window [K - 1, C]` (oldest first, zeros before the context's start):
/// `out[i, c] = silu(sum_{j < K-1} w[c, j] window[j, c] + w[c, K-1] x[i, c])`.
pub fn causal_conv1d_silu_read(
    window: &[f32],
    x: &[f32],
    channels: usize,
    weight: &[f32],
    kernel: usize,
) -> Vec<f32> {
    let mut base = vec![0.0f32; channels];
    for (j, row) in window.chunks_exact(channels).enumerate() {
        for (c, (b, &xv)) in base.iter_mut().zip(row).enumerate() {
            *b += weight[c * kernel + j] * xv;
        }
    }
    let last: Vec<f32> = (0..channels)
        .map(|c| weight[c * kernel + kernel - 1])
        .collect();
    let mut out = x.to_vec();
    out.par_chunks_mut(channels).for_each(|o| {
        for ((v, b), w) in o.iter_mut().zip(&base).zip(&last) {
            *v = *b + *w * *v;
        }
        silu_inplace(o);
    });
    out
}
