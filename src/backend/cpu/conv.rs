//! Causal depthwise conv1d followed by SiLU, over token-major `[T, C]` activations.

use super::activation::silu;

/// `out[t, c] = silu(sum_j w[c, j] * x[t - (K - 1) + j, c])`, with zeros before the first token.
/// `weight` is `[C, K]` (PyTorch's `[C, 1, K]` without the group axis).
pub fn causal_conv1d_silu(x: &[f32], seq: usize, channels: usize, weight: &[f32], kernel: usize) -> Vec<f32> {
    // Tap-major weights let the inner loop run over contiguous channels.
    let mut taps = vec![0.0f32; kernel * channels];
    for c in 0..channels {
        for j in 0..kernel {
            taps[j * channels + c] = weight[c * kernel + j];
        }
    }
    let mut out = vec![0.0f32; seq * channels];
    for t in 0..seq {
        let o = &mut out[t * channels..(t + 1) * channels];
        for j in 0..kernel {
            let Some(src_t) = (t + j).checked_sub(kernel - 1) else {
                continue;
            };
            let src = &x[src_t * channels..(src_t + 1) * channels];
            for ((ov, &xv), &wv) in o.iter_mut().zip(src).zip(&taps[j * channels..(j + 1) * channels]) {
                *ov += wv * xv;
            }
        }
        o.iter_mut().for_each(|v| *v = silu(*v));
    }
    out
}
