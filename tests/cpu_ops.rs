//! CPU kernels against plain closed-form implementations in f64, on random shapes that are not
//! multiples of the block sizes. Seeds are fixed; each failure prints the op and its shape.

use glam_engine::backend::cpu::activation::{exp, gelu_inplace, Gelu};
use glam_engine::backend::cpu::attention::{attention, AttentionDims};
use glam_engine::backend::cpu::conv::causal_conv1d_silu;
use glam_engine::backend::cpu::delta_rule::{chunked, recurrent, step, HeadDims, HeadInputs};
use glam_engine::backend::cpu::matmul::{linear, matmul, Mat};
use glam_engine::backend::cpu::norm::{gated_rms_norm, l2_norm, rms_norm};
use glam_engine::backend::cpu::rope::{apply_rope, frequency_rows, inv_freq, rope_tables};
use glam_engine::tensor::random::uniform;
use glam_engine::tensor::{Weight, WeightDtype};

fn rel(out: &[f32], want: &[f64]) -> f64 {
    assert_eq!(out.len(), want.len());
    let num: f64 = out
        .iter()
        .zip(want)
        .map(|(&a, &b)| (f64::from(a) - b).powi(2))
        .sum();
    let den: f64 = want.iter().map(|b| b * b).sum();
    (num / den.max(1e-300)).sqrt()
}

fn assert_close(op: &str, out: &[f32], want: &[f64], tol: f64) {
    assert!(out.iter().all(|v| v.is_finite()), "{op}: non-finite output");
    let e = rel(out, want);
    assert!(e <= tol, "{op}: rel err {e:.2e} > {tol:e}");
}

fn silu64(x: f64) -> f64 {
    x / (1.0 + (-x).exp())
}

/// `erf` in f64 by its Taylor series (exact to about 1e-9 up to |x| = 4, where 1 - erf is
/// 1.5e-8).
fn erf64(x: f64) -> f64 {
    if x.abs() > 4.0 {
        return x.signum();
    }
    let (mut term, mut sum) = (x, x);
    for n in 1..200 {
        term *= -x * x / n as f64;
        sum += term / (2 * n + 1) as f64;
    }
    sum * 2.0 / std::f64::consts::PI.sqrt()
}

#[test]
fn gelus_match_their_closed_forms() {
    let x: Vec<f32> = (0..20_001).map(|i| -10.0 + i as f32 * 1e-3).collect();
    type Form = (Gelu, fn(f64) -> f64);
    let forms: [Form; 3] = [
        (Gelu::Tanh, |x| {
            0.5 * x
                * (1.0 + ((2.0 / std::f64::consts::PI).sqrt() * (x + 0.044715 * x.powi(3))).tanh())
        }),
        (Gelu::Erf, |x| 0.5 * x * (1.0 + erf64(x / 2f64.sqrt()))),
        (Gelu::Quick, |x| x / (1.0 + (-1.702 * x).exp())),
    ];
    for (kind, f) in forms {
        let mut out = x.clone();
        gelu_inplace(&mut out, kind);
        let want: Vec<f64> = x.iter().map(|&v| f(f64::from(v))).collect();
        let worst = out
            .iter()
            .zip(&want)
            .map(|(&o, &w)| (f64::from(o) - w).abs())
            .fold(0.0, f64::max);
        assert!(worst < 2e-6, "{kind:?}: max abs err {worst:.2e}");
    }
}

#[test]
fn exp_matches_f64() {
    let mut worst = 0.0f64;
    for i in 0..200_000 {
        let x = -87.0 + 175.0 * (i as f64) / 200_000.0;
        let got = f64::from(exp(x as f32));
        let want = (x as f32 as f64).exp();
        worst = worst.max(((got - want) / want).abs());
    }
    assert!(worst < 3e-7, "exp: worst relative error {worst:.2e}");
    assert_eq!(exp(f32::NEG_INFINITY), 0.0);
    assert_eq!(exp(-100.0), 0.0);
    assert_eq!(exp(0.0), 1.0);
}

#[test]
fn matmul_strided_matches_naive() {
    for &(m, n, k) in &[(1, 1, 1), (7, 13, 5), (65, 33, 129), (130, 257, 64)] {
        let a = uniform(1, "a", m * k, 1.0);
        let b = uniform(2, "b", n * k, 1.0);
        // b is stored [n, k] and read transposed, as linear layers read weights.
        let mut c = uniform(3, "c", m * n, 1.0);
        let c0 = c.clone();
        matmul(
            m,
            n,
            k,
            Mat::rows(&a, k),
            Mat::transposed(&b, k),
            &mut c,
            n,
            true,
            true,
        );
        let want: Vec<f64> = (0..m * n)
            .map(|idx| {
                let (i, j) = (idx / n, idx % n);
                f64::from(c0[idx])
                    + (0..k)
                        .map(|x| f64::from(a[i * k + x]) * f64::from(b[j * k + x]))
                        .sum::<f64>()
            })
            .collect();
        assert_close(
            &format!("matmul(m={m}, n={n}, k={k}, accumulate)"),
            &c,
            &want,
            1e-6,
        );
    }
}

#[test]
fn linear_over_every_dtype_matches_naive() {
    // n spans more than one widened block of 512 rows; m both orders of the product.
    for m in [37, 530] {
        linear_over_every_dtype(m);
    }
}

fn linear_over_every_dtype(m: usize) {
    let (n, k) = (600, 70);
    let x = uniform(4, "x", m * k, 1.0);
    let w32 = uniform(5, "w", n * k, 0.2);
    let bias = uniform(6, "bias", n, 1.0);
    for dtype in [WeightDtype::F32, WeightDtype::BF16, WeightDtype::F16] {
        let w = match dtype {
            WeightDtype::F32 => Weight::from_f32("w", &[n, k], &w32),
            WeightDtype::BF16 => Weight::from_bf16(
                "w",
                &[n, k],
                &w32.iter()
                    .map(|&v| half::bf16::from_f32(v))
                    .collect::<Vec<_>>(),
            ),
            WeightDtype::F16 => Weight::from_f16(
                "w",
                &[n, k],
                &w32.iter()
                    .map(|&v| half::f16::from_f32(v))
                    .collect::<Vec<_>>(),
            ),
        };
        let stored = w.to_f32(); // the rounded weights the product must use exactly
        let mut y = vec![0.0f32; m * n];
        linear(&x, m, &w, Some(&bias), &mut y);
        let want: Vec<f64> = (0..m * n)
            .map(|idx| {
                let (i, j) = (idx / n, idx % n);
                f64::from(bias[j])
                    + (0..k)
                        .map(|t| f64::from(x[i * k + t]) * f64::from(stored[j * k + t]))
                        .sum::<f64>()
            })
            .collect();
        assert_close(
            &format!("linear({dtype:?}, m={m}, n={n}, k={k})"),
            &y,
            &want,
            1e-6,
        );
    }
}

/// At bf16 precision a linear layer is the product of the input and the weight both rounded to
/// bf16 (to nearest even), accumulated in f32: checked against that in f64 for each stored
/// dtype, and shown to differ from the f32 path by more than the bound.
#[test]
fn linear_with_bf16_products_matches_rounded_naive() {
    let bf16 = |v: f32| f64::from(half::bf16::from_f32(v).to_f32());
    let (m, n, k) = (19, 530, 83);
    let x = uniform(7, "x", m * k, 1.0);
    let w32 = uniform(8, "w", n * k, 0.2);
    let bias = uniform(9, "bias", n, 1.0);
    let rounded = |w: &[f32]| -> Vec<f64> { w.iter().map(|&v| bf16(v)).collect() };
    let stored_f16: Vec<half::f16> = w32.iter().map(|&v| half::f16::from_f32(v)).collect();
    let as_f16 = Weight::from_f16("w", &[n, k], &stored_f16);
    for (dtype, w, want_w) in [
        ("f32", Weight::from_f32("w", &[n, k], &w32), rounded(&w32)),
        ("f16", as_f16.clone(), rounded(&as_f16.to_f32())),
    ] {
        let packed = w.for_bf16_products();
        assert!(packed.bf16_products() && packed.dtype == WeightDtype::BF16);
        let want: Vec<f64> = (0..m * n)
            .map(|idx| {
                let (i, j) = (idx / n, idx % n);
                f64::from(bias[j])
                    + (0..k)
                        .map(|t| bf16(x[i * k + t]) * want_w[j * k + t])
                        .sum::<f64>()
            })
            .collect();
        let mut y = vec![0.0f32; m * n];
        linear(&x, m, &packed, Some(&bias), &mut y);
        let op = format!("linear(bf16 products of {dtype}, m={m}, n={n}, k={k})");
        assert_close(&op, &y, &want, 1e-6);
        let mut y32 = vec![0.0f32; m * n];
        linear(&x, m, &w, Some(&bias), &mut y32);
        let apart = rel(&y32, &want);
        assert!(
            apart > 1e-4,
            "{op}: the f32 path is only {apart:.1e} from it"
        );
    }
}

#[test]
fn norms_match_closed_form() {
    let (rows, dim) = (70, 96);
    let x = uniform(7, "x", rows * dim, 3.0);
    let w = uniform(8, "w", dim, 1.0);
    let z = uniform(9, "z", rows * dim, 4.0);
    for offset in [0.0f32, 1.0] {
        let mut y = x.clone();
        rms_norm(&mut y, &w, 1e-6, offset);
        let mut g = x.clone();
        gated_rms_norm(&mut g, &z, &w, 1e-6);
        let mut l = x.clone();
        l2_norm(&mut l, dim, 1e-6, 0.5);
        let (mut want_y, mut want_g, mut want_l) = (vec![], vec![], vec![]);
        for r in 0..rows {
            let row = &x[r * dim..(r + 1) * dim];
            let ss: f64 = row.iter().map(|&v| f64::from(v).powi(2)).sum();
            let inv = 1.0 / (ss / dim as f64 + 1e-6).sqrt();
            let inv_l2 = 1.0 / (ss + 1e-6).sqrt();
            for (c, &v) in row.iter().enumerate() {
                let xh = f64::from(v) * inv;
                want_y.push(xh * (f64::from(offset) + f64::from(w[c])));
                want_g.push(f64::from(w[c]) * xh * silu64(f64::from(z[r * dim + c])));
                want_l.push(f64::from(v) * inv_l2 * 0.5);
            }
        }
        assert_close(
            &format!("rms_norm(rows={rows}, dim={dim}, offset={offset})"),
            &y,
            &want_y,
            1e-6,
        );
        assert_close(
            &format!("gated_rms_norm(rows={rows}, dim={dim})"),
            &g,
            &want_g,
            1e-6,
        );
        assert_close(
            &format!("l2_norm(rows={rows}, dim={dim})"),
            &l,
            &want_l,
            1e-6,
        );
    }
}

#[test]
#[allow(clippy::needless_range_loop)] // the reference indexes as the formula reads
fn rope_matches_rotation_formula() {
    let (tokens, heads, d, rot) = (23, 3, 20, 12);
    let half = rot / 2;
    let sections = Some([2, 2, 2]);
    let rows = frequency_rows(half, sections);
    assert_eq!(rows, vec![0, 1, 2, 0, 1, 2]);
    // Qwen3.5-0.8B: row 2 ends at j = 29 (< 3 * 10), row 1 runs to j = 31 (< 3 * 11).
    assert_eq!(frequency_rows(32, Some([11, 11, 10]))[29..], [2, 0, 1]);
    let pos: Vec<Vec<i64>> = (0..3)
        .map(|r| (0..tokens as i64).map(|t| t * (r + 1) + 3 * r).collect())
        .collect();
    let freqs = inv_freq(10_000.0, rot);
    let (cos, sin) = rope_tables([&pos[0], &pos[1], &pos[2]], &freqs, &rows);
    let x = uniform(10, "x", tokens * heads * d, 1.0);
    let mut y = x.clone();
    apply_rope(&mut y, heads, d, half, &cos, &sin);
    let mut want = vec![0.0f64; x.len()];
    for t in 0..tokens {
        for h in 0..heads {
            let base = (t * heads + h) * d;
            for i in 0..d {
                want[base + i] = f64::from(x[base + i]);
            }
            for j in 0..half {
                let theta = 10_000f64.powf(-((2 * j) as f64) / rot as f64);
                let angle = pos[rows[j]][t] as f64 * theta;
                let (a, b) = (f64::from(x[base + j]), f64::from(x[base + j + half]));
                want[base + j] = a * angle.cos() - b * angle.sin();
                want[base + j + half] = b * angle.cos() + a * angle.sin();
            }
        }
    }
    assert_close(
        &format!("rope(tokens={tokens}, heads={heads}, d={d}, rot={rot})"),
        &y,
        &want,
        1e-6,
    );
}

#[test]
fn conv_matches_naive() {
    let (seq, ch, kernel) = (37, 19, 4);
    let x = uniform(11, "x", seq * ch, 1.0);
    let w = uniform(12, "w", ch * kernel, 1.0);
    let mut out = vec![0.0f32; seq * ch];
    causal_conv1d_silu(&x, ch, &w, kernel, &mut out);
    let want: Vec<f64> = (0..seq * ch)
        .map(|idx| {
            let (t, c) = (idx / ch, idx % ch);
            let s: f64 = (0..kernel)
                .filter(|&j| t + j + 1 >= kernel)
                .map(|j| f64::from(w[c * kernel + j]) * f64::from(x[(t + j + 1 - kernel) * ch + c]))
                .sum();
            silu64(s)
        })
        .collect();
    assert_close(
        &format!("causal_conv1d_silu(seq={seq}, ch={ch}, k={kernel})"),
        &out,
        &want,
        1e-6,
    );
}

#[test]
fn attention_matches_naive_softmax() {
    // (batch, queries, keys, heads, kv_heads, d, causal): decoders' causal self-attention, an
    // encoder's over all keys, and a few queries reading more keys (a pooling probe).
    for &(batch, seq, keys, heads, kv, d, causal) in &[
        (1, 1, 1, 2, 1, 8, true),
        (2, 65, 65, 4, 2, 16, true),
        (1, 130, 130, 3, 3, 24, true),
        (2, 70, 70, 4, 4, 16, false),
        (3, 1, 97, 2, 2, 8, false),
    ] {
        let q = uniform(13, "q", batch * seq * heads * d, 1.0);
        let k = uniform(14, "k", batch * keys * kv * d, 1.0);
        let v = uniform(15, "v", batch * keys * kv * d, 1.0);
        // Left padding on the first sequence, right padding on the last.
        let valid: Vec<bool> = (0..batch * keys)
            .map(|i| {
                let (b, t) = (i / keys, i % keys);
                let left_pad = b == 0 && t < keys / 5;
                let right_pad = b == batch - 1 && batch > 1 && t + 3 >= keys;
                !(left_pad || right_pad)
            })
            .collect();
        let dims = if causal {
            AttentionDims::causal(batch, seq, heads, kv, d)
        } else {
            AttentionDims::full(batch, seq, keys, heads, kv, d)
        };
        let scale = (d as f32).powf(-0.5);
        let mut out = vec![0.0f32; q.len()];
        attention(&q, &k, &v, Some(&valid), dims, scale, &mut out);
        let mut want = vec![0.0f64; q.len()];
        for b in 0..batch {
            for h in 0..heads {
                let hk = h / (heads / kv);
                for t in 0..seq {
                    let qo = ((b * seq + t) * heads + h) * d;
                    let seen = if causal { t + 1 } else { keys };
                    let ks: Vec<usize> = (0..seen).filter(|&s| valid[b * keys + s]).collect();
                    let scores: Vec<f64> = ks
                        .iter()
                        .map(|&s| {
                            let ko = ((b * keys + s) * kv + hk) * d;
                            (0..d)
                                .map(|i| f64::from(q[qo + i]) * f64::from(k[ko + i]))
                                .sum::<f64>()
                                * f64::from(scale)
                        })
                        .collect();
                    let max = scores.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                    let z: f64 = scores.iter().map(|s| (s - max).exp()).sum();
                    for (&s, sc) in ks.iter().zip(&scores) {
                        let p = (sc - max).exp() / z;
                        let vo = ((b * keys + s) * kv + hk) * d;
                        for i in 0..d {
                            want[qo + i] += p * f64::from(v[vo + i]);
                        }
                    }
                }
            }
        }
        assert_close(
            &format!("attention(batch={batch}, seq={seq}, keys={keys}, heads={heads}, kv={kv}, d={d}, causal={causal})"),
            &out,
            &want,
            2e-6,
        );
    }
}

/// q, k, v, g, beta of one head.
type Head = (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>);

/// Normalised random head inputs as the Gated DeltaNet feeds them.
fn head_inputs(seed: u64, seq: usize, dk: usize, dv: usize) -> Head {
    let mut q = uniform(seed, "q", seq * dk, 1.0);
    let mut k = uniform(seed, "k", seq * dk, 1.0);
    l2_norm(&mut q, dk, 1e-6, (dk as f32).powf(-0.5));
    l2_norm(&mut k, dk, 1e-6, 1.0);
    let v = uniform(seed, "v", seq * dv, 1.0);
    // Decays from strong (e^-4) to none, betas over (0, 1).
    let g: Vec<f32> = uniform(seed, "g", seq, 1.0)
        .iter()
        .map(|u| -2.0 * (u + 1.0))
        .collect();
    let beta: Vec<f32> = uniform(seed, "beta", seq, 1.0)
        .iter()
        .map(|u| 0.5 + 0.49 * u)
        .collect();
    (q, k, v, g, beta)
}

#[test]
fn chunked_delta_rule_matches_recurrence() {
    for &(seq, dk, dv) in &[
        (1, 8, 8),
        (63, 16, 24),
        (64, 16, 16),
        (65, 32, 16),
        (150, 24, 40),
    ] {
        let (q, k, v, g, beta) = head_inputs(seq as u64, seq, dk, dv);
        let x = HeadInputs {
            q: &q,
            k: &k,
            v: &v,
            g: &g,
            beta: &beta,
        };
        let dims = HeadDims { seq, dk, dv };
        let init = uniform(99, "state", dk * dv, 0.5);
        let (mut s_chunk, mut s_rec) = (init.clone(), init.clone());
        let (mut o_chunk, mut o_rec) = (vec![0.0f32; seq * dv], vec![0.0f32; seq * dv]);
        chunked(&x, dims, &mut s_chunk, &mut o_chunk);
        recurrent(&x, dims, &mut s_rec, &mut o_rec);
        let as64 = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<_>>();
        assert_close(
            &format!("delta_rule chunked vs recurrent output (seq={seq}, dk={dk}, dv={dv})"),
            &o_chunk,
            &as64(&o_rec),
            2e-6,
        );
        assert_close(
            &format!("delta_rule chunked vs recurrent state (seq={seq}, dk={dk}, dv={dv})"),
            &s_chunk,
            &as64(&s_rec),
            2e-6,
        );
    }
}

#[test]
fn delta_step_matches_closed_form_read() {
    // o = e^g S^T q + delta (k . q), delta = beta (v - e^g S^T k): the query read of
    // docs/design.md section 2.
    let (dk, dv) = (12, 9);
    let (q, k, v, g, beta) = head_inputs(5, 1, dk, dv);
    let s0 = uniform(6, "s", dk * dv, 1.0);
    let mut state = s0.clone();
    let mut o = vec![0.0f32; dv];
    step(&q, &k, &v, g[0], beta[0], &mut state, &mut o);
    let e = f64::from(g[0]).exp();
    let kq: f64 = (0..dk).map(|i| f64::from(k[i]) * f64::from(q[i])).sum();
    let want: Vec<f64> = (0..dv)
        .map(|j| {
            let stq: f64 = (0..dk)
                .map(|i| f64::from(s0[i * dv + j]) * f64::from(q[i]))
                .sum();
            let stk: f64 = (0..dk)
                .map(|i| f64::from(s0[i * dv + j]) * f64::from(k[i]))
                .sum();
            let delta = f64::from(beta[0]) * (f64::from(v[j]) - e * stk);
            e * stq + delta * kq
        })
        .collect();
    assert_close("delta_rule step vs closed-form read", &o, &want, 1e-6);
}
