//! Normalisations over the last dimension: RMSNorm in its two forms, the gated RMSNorm of the
//! Gated DeltaNet output, and L2 normalisation. Sums run in f64 so the reference is the careful one.

use multiversion::multiversion;
use rayon::prelude::*;

use super::activation::silu;

const PAR_ROWS: usize = 64;

#[inline]
fn inv_rms(row: &[f32], eps: f32) -> f32 {
    let ss: f64 = row.iter().map(|&v| f64::from(v) * f64::from(v)).sum();
    1.0 / ((ss / row.len() as f64) as f32 + eps).sqrt()
}

/// In place over rows of `weight.len()`: `x = x_hat * (offset + w)`, `x_hat = x / rms(x)`.
/// Qwen3 uses `offset = 0` (`w * x_hat`), Qwen3.5 `offset = 1` (`(1 + w) * x_hat`).
pub fn rms_norm(x: &mut [f32], weight: &[f32], eps: f32, offset: f32) {
    let dim = weight.len();
    let body = |row: &mut [f32]| rms_norm_row(row, weight, eps, offset);
    if x.len() >= PAR_ROWS * dim {
        x.par_chunks_mut(dim).for_each(body);
    } else {
        x.chunks_mut(dim).for_each(body);
    }
}

#[multiversion(targets = "simd")]
fn rms_norm_row(row: &mut [f32], weight: &[f32], eps: f32, offset: f32) {
    let r = inv_rms(row, eps);
    for (v, w) in row.iter_mut().zip(weight) {
        *v = *v * r * (offset + w);
    }
}

/// In place over rows of `weight.len()`: `x = w * x_hat * silu(z)`.
pub fn gated_rms_norm(x: &mut [f32], z: &[f32], weight: &[f32], eps: f32) {
    let dim = weight.len();
    x.par_chunks_mut(dim)
        .zip(z.par_chunks(dim))
        .for_each(|(row, zr)| gated_row(row, zr, weight, eps));
}

#[multiversion(targets = "simd")]
fn gated_row(row: &mut [f32], z: &[f32], weight: &[f32], eps: f32) {
    let r = inv_rms(row, eps);
    for ((v, w), g) in row.iter_mut().zip(weight).zip(z) {
        *v = w * (*v * r) * silu(*g);
    }
}

/// Groups of columns to L2-normalise inside each row of a matrix.
#[derive(Clone, Copy, Debug)]
pub struct L2Groups {
    pub rows: usize,
    /// Row stride of the matrix.
    pub stride: usize,
    /// Column of the first group.
    pub first: usize,
    pub dim: usize,
    pub groups: usize,
    /// Groups before `split` are scaled by `scale_a`, the rest by `scale_b`.
    pub split: usize,
    pub scale_a: f32,
    pub scale_b: f32,
}

/// [`l2_norm`] of each group of columns `g` names, in place.
pub fn l2_norm_groups(x: &mut [f32], g: L2Groups, eps: f32) {
    x[..g.rows * g.stride]
        .par_chunks_exact_mut(g.stride)
        .for_each(|row| {
            for i in 0..g.groups {
                let scale = if i < g.split { g.scale_a } else { g.scale_b };
                let at = g.first + i * g.dim;
                l2_norm(&mut row[at..at + g.dim], g.dim, eps, scale);
            }
        });
}

/// In place over rows of `dim`: `x = x / sqrt(sum(x^2) + eps) * scale`. Runs on the calling
/// thread: it is applied per attention head, inside tasks that are already parallel.
#[multiversion(targets = "simd")]
pub fn l2_norm(x: &mut [f32], dim: usize, eps: f32, scale: f32) {
    for row in x.chunks_mut(dim) {
        let ss: f64 = row.iter().map(|&v| f64::from(v) * f64::from(v)).sum();
        let r = 1.0 / (ss as f32 + eps).sqrt();
        for v in row.iter_mut() {
            *v = *v * r * scale;
        }
    }
}

/// In place over rows of `weight.len()`: `x = (x - mean) / sqrt(var + eps) * w + b` (biased
/// variance, as `nn.LayerNorm`).
pub fn layer_norm(x: &mut [f32], weight: &[f32], bias: &[f32], eps: f32) {
    for row in x.chunks_mut(weight.len()) {
        let n = row.len() as f64;
        let mean = row.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let var = row
            .iter()
            .map(|&v| (f64::from(v) - mean).powi(2))
            .sum::<f64>()
            / n;
        let inv = 1.0 / (var + f64::from(eps)).sqrt();
        for ((v, w), b) in row.iter_mut().zip(weight).zip(bias) {
            *v = ((f64::from(*v) - mean) * inv) as f32 * w + b;
        }
    }
}
