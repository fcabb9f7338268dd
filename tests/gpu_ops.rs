//! Every GPU kernel against the CPU reference on random inputs, with shapes off the tile sizes
//! and sizes that need many workgroups. Output buffers carry guard words that must come back
//! untouched. Without a GPU adapter (not even a software one) each test says so and returns.
//! CI runs these on the software Vulkan driver (llvmpipe).

use glam::backend::cpu;
use glam::backend::gpu::{self, Gpu, GpuBuffer, GUARD_WORD};
use glam::tensor::random::uniform;

const GUARD: usize = 16;

fn device() -> Option<Gpu> {
    match Gpu::new(true) {
        Ok(g) => Some(g),
        Err(e) => {
            eprintln!("skipped: {e} (install a Vulkan driver, e.g. Debian's mesa-vulkan-drivers)");
            None
        }
    }
}

/// Reads `buf` back, checks its guard words, and compares it with `want`.
fn check(gpu: &Gpu, op: &str, buf: &GpuBuffer, want: &[f32], tol: f64) {
    let all = gpu.download_all(buf).unwrap();
    assert!(
        all[buf.len..]
            .iter()
            .all(|v| v.to_bits() == GUARD_WORD.to_bits()),
        "{op}: a guard word was overwritten"
    );
    let got = &all[..buf.len];
    assert!(got.iter().all(|v| v.is_finite()), "{op}: non-finite output");
    let num: f64 = got
        .iter()
        .zip(want)
        .map(|(a, b)| f64::from(a - b).powi(2))
        .sum();
    let den: f64 = want.iter().map(|b| f64::from(*b).powi(2)).sum();
    let err = (num / den.max(1e-300)).sqrt();
    println!("{op}: rel err {err:.2e}");
    assert!(err <= tol, "{op}: rel err {err:.2e} > {tol:e}");
}

/// f32 kernels against the CPU: relative error at most 1e-5.
const TOL: f64 = 1e-5;

#[test]
fn linear_matches_cpu() {
    let Some(gpu) = device() else { return };
    for &(m, n, k, with_bias) in &[
        (1, 1, 1, false),
        (7, 13, 5, true),
        (65, 33, 129, true),
        (130, 257, 64, false),
        (3, 1024, 96, true),
    ] {
        let x = uniform(1, "x", m * k, 1.0);
        let w = uniform(2, "w", n * k, 0.5);
        let bias = uniform(3, "b", n, 1.0);
        let mut want = vec![0.0f32; m * n];
        let weight = glam::tensor::Weight::from_f32("w", &[n, k], &w);
        cpu::matmul::linear(&x, m, &weight, with_bias.then_some(&bias[..]), &mut want);
        let (gx, gw, gb) = (gpu.upload(&x), gpu.upload(&w), gpu.upload(&bias));
        let y = gpu.upload_guarded(&vec![0.0; m * n], GUARD);
        gpu::matmul::linear(&gpu, &gx, m, &gw, n, k, with_bias.then_some(&gb), &y);
        check(
            &gpu,
            &format!("linear(m={m}, n={n}, k={k}, bias={with_bias})"),
            &y,
            &want,
            TOL,
        );
    }
}

#[test]
fn rms_norm_matches_cpu() {
    let Some(gpu) = device() else { return };
    for &(rows, dim, offset) in &[(1, 7, 0.0), (70, 96, 1.0), (5, 1024, 0.0), (300, 48, 1.0)] {
        let x = uniform(4, "x", rows * dim, 3.0);
        let w = uniform(5, "w", dim, 1.0);
        let mut want = x.clone();
        cpu::norm::rms_norm(&mut want, &w, 1e-6, offset);
        let gx = gpu.upload_guarded(&x, GUARD);
        gpu::norm::rms_norm(&gpu, &gx, &gpu.upload(&w), 1e-6, offset);
        check(
            &gpu,
            &format!("rms_norm(rows={rows}, dim={dim}, offset={offset})"),
            &gx,
            &want,
            TOL,
        );
    }
}

#[test]
fn rope_matches_cpu() {
    let Some(gpu) = device() else { return };
    for &(tokens, heads, d, rot) in &[(23, 3, 20, 12), (130, 2, 256, 64), (1, 1, 2, 2)] {
        let half = rot / 2;
        let pos: Vec<Vec<i64>> = (0..3)
            .map(|r| (0..tokens as i64).map(|t| t * (r + 1) - 5).collect())
            .collect();
        let rows = cpu::rope::frequency_rows(half, Some([half.div_ceil(3), half / 3, half / 3]));
        let (cos, sin) = cpu::rope::rope_tables(
            [&pos[0], &pos[1], &pos[2]],
            &cpu::rope::inv_freq(1e6, rot),
            &rows,
        );
        let x = uniform(6, "x", tokens * heads * d, 1.0);
        let mut want = x.clone();
        cpu::rope::apply_rope(&mut want, heads, d, half, &cos, &sin);
        let gx = gpu.upload_guarded(&x, GUARD);
        gpu::rope::apply_rope(
            &gpu,
            &gx,
            heads,
            d,
            half,
            &gpu.upload(&cos),
            &gpu.upload(&sin),
        );
        check(
            &gpu,
            &format!("rope(tokens={tokens}, heads={heads}, d={d}, rot={rot})"),
            &gx,
            &want,
            TOL,
        );
    }
}

#[test]
fn pointwise_ops_match_cpu() {
    let Some(gpu) = device() else { return };
    // 70_001 values need more workgroups than one row of the grid holds at 256 per group.
    for &n in &[1usize, 1000, 70_001] {
        let a = uniform(7, "a", n, 6.0);
        let b = uniform(8, "b", n, 6.0);
        let mut want = a.clone();
        cpu::activation::swiglu(&mut want, &b);
        let ga = gpu.upload_guarded(&a, GUARD);
        gpu::activation::swiglu(&gpu, &ga, &gpu.upload(&b));
        check(&gpu, &format!("swiglu(n={n})"), &ga, &want, TOL);

        let mut want = a.clone();
        cpu::activation::sigmoid_gate(&mut want, &b);
        let ga = gpu.upload_guarded(&a, GUARD);
        gpu::activation::sigmoid_gate(&gpu, &ga, &gpu.upload(&b));
        check(&gpu, &format!("sigmoid_gate(n={n})"), &ga, &want, TOL);

        let want: Vec<f32> = a.iter().zip(&b).map(|(x, y)| x + y).collect();
        let ga = gpu.upload_guarded(&a, GUARD);
        gpu::activation::add(&gpu, &ga, &gpu.upload(&b));
        check(&gpu, &format!("add(n={n})"), &ga, &want, 0.0);
    }
}

#[test]
fn attention_matches_cpu() {
    let Some(gpu) = device() else { return };
    for &(batch, seq, heads, kv, d) in &[
        (1, 1, 2, 1, 8),
        (2, 65, 4, 2, 16),
        (1, 130, 3, 3, 24),
        (1, 70, 4, 2, 256),
    ] {
        let q = uniform(9, "q", batch * seq * heads * d, 1.0);
        let k = uniform(10, "k", batch * seq * kv * d, 1.0);
        let v = uniform(11, "v", batch * seq * kv * d, 1.0);
        // Left padding on the first sequence, right padding on the last.
        let padded = |i: usize| {
            (i < seq && i % seq < seq / 5)
                || (batch > 1 && i / seq == batch - 1 && i % seq + 3 >= seq)
        };
        let valid: Vec<bool> = (0..batch * seq).map(|i| !padded(i)).collect();
        let dims = cpu::attention::AttentionDims {
            batch,
            seq,
            heads,
            kv_heads: kv,
            head_dim: d,
        };
        let scale = (d as f32).powf(-0.5);
        let mut want = vec![0.0f32; q.len()];
        cpu::attention::causal_attention(&q, &k, &v, Some(&valid), dims, scale, &mut want);
        let mask: Vec<u32> = valid.iter().map(|&b| u32::from(b)).collect();
        let out = gpu.upload_guarded(&vec![0.0; q.len()], GUARD);
        gpu::attention::causal_attention(
            &gpu,
            &gpu.upload(&q),
            &gpu.upload(&k),
            &gpu.upload(&v),
            &gpu.upload_u32(&mask),
            dims,
            scale,
            &out,
        )
        .unwrap();
        check(
            &gpu,
            &format!("attention(batch={batch}, seq={seq}, heads={heads}, kv={kv}, d={d})"),
            &out,
            &want,
            TOL,
        );
    }
}
