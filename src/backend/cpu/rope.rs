//! Rotary position embedding: NeoX-style rotation of the first `rot_dim` features of each head,
//! with frequencies drawn from one of three position rows (interleaved multi-section RoPE).

/// `inv_freq[j] = 1 / theta^(2j / rot_dim)` for `j < rot_dim / 2`, evaluated in f32 as PyTorch does.
pub fn inv_freq(theta: f64, rot_dim: usize) -> Vec<f32> {
    (0..rot_dim / 2)
        .map(|j| 1.0 / (theta as f32).powf((2 * j) as f32 / rot_dim as f32))
        .collect()
}

/// Which position row (0, 1, 2) drives each frequency. With `sections = [s0, s1, s2]` in the
/// interleaved layout of Qwen3.5, frequency `j` uses row 1 when `j % 3 == 1 && j < 3 * s1`,
/// row 2 when `j % 3 == 2 && j < 3 * s2`, and row 0 otherwise. `None` means row 0 throughout.
pub fn frequency_rows(half: usize, sections: Option<[usize; 3]>) -> Vec<usize> {
    (0..half)
        .map(|j| match sections {
            // `j / 3 < s` is `j < 3 * s` without overflowing on a huge section.
            Some(s) if j % 3 == 1 && j / 3 < s[1] => 1,
            Some(s) if j % 3 == 2 && j / 3 < s[2] => 2,
            _ => 0,
        })
        .collect()
}

/// Cos and sin tables `[tokens, half]` for `positions`, three rows of `tokens` values each.
pub fn rope_tables(
    positions: [&[i64]; 3],
    inv_freq: &[f32],
    rows: &[usize],
) -> (Vec<f32>, Vec<f32>) {
    let tokens = positions[0].len();
    let half = inv_freq.len();
    let mut cos = vec![0.0f32; tokens * half];
    let mut sin = vec![0.0f32; tokens * half];
    for t in 0..tokens {
        for j in 0..half {
            let angle = positions[rows[j]][t] as f32 * inv_freq[j];
            cos[t * half + j] = angle.cos();
            sin[t * half + j] = angle.sin();
        }
    }
    (cos, sin)
}

/// Rotates `x[tokens, heads, head_dim]` in place: for `i < half`,
/// `(x_i, x_{i+half}) <- (x_i cos - x_{i+half} sin, x_{i+half} cos + x_i sin)`; features past
/// `2 * half` pass through.
pub fn apply_rope(
    x: &mut [f32],
    heads: usize,
    head_dim: usize,
    half: usize,
    cos: &[f32],
    sin: &[f32],
) {
    for (t, tok) in x.chunks_exact_mut(heads * head_dim).enumerate() {
        let (c, s) = (
            &cos[t * half..(t + 1) * half],
            &sin[t * half..(t + 1) * half],
        );
        for head in tok.chunks_exact_mut(head_dim) {
            let (lo, hi) = head[..2 * half].split_at_mut(half);
            for i in 0..half {
                let (a, b) = (lo[i], hi[i]);
                lo[i] = a * c[i] - b * s[i];
                hi[i] = b * c[i] + a * s[i];
            }
        }
    }
}
