//! Every GPU kernel against the CPU reference on random inputs, with shapes off the tile sizes
//! and sizes that need many workgroups. Output buffers carry guard words that must come back
//! untouched. Without a GPU adapter (not even a software one) each test says so and returns.
//! CI runs these on the software Vulkan driver (llvmpipe).

use glam_engine::backend::cpu;
use glam_engine::backend::gpu::matmul::{GpuWeight, WeightStorage};
use glam_engine::backend::gpu::{self, Gpu, GpuBuffer, GUARD_WORD};
use glam_engine::tensor::random::uniform;

const GUARD: usize = 16;

fn device() -> Option<Gpu> {
    Gpu::new(true).map_err(skip).ok()
}

/// The device once per build of the reducing kernels (norms, softmax, split-K): over subgroup
/// operations where the adapter has them (and f16 products on its matrix units where it has
/// those), then through workgroup memory (and the tiled GEMM).
fn builds() -> Vec<Gpu> {
    let Some(first) = device() else {
        return Vec::new();
    };
    if !first.subgroups() {
        return vec![first];
    }
    let mut second = device().expect("the adapter opened once");
    second.set_subgroups(false);
    vec![first, second]
}

/// Where the adapter has subgroups (llvmpipe does, in CI), both builds of the reducing kernels
/// are what the tests below run, so that neither goes unchecked.
#[test]
fn both_builds_run_where_the_adapter_has_subgroups() {
    let Some(gpu) = device() else { return };
    let wanted = gpu.adapter.subgroup_sizes.is_some()
        && !std::env::var("GLAM_GPU_SUBGROUPS").is_ok_and(|v| v == "0");
    assert_eq!(gpu.subgroups(), wanted, "{:?}", gpu.adapter);
    let builds = builds();
    assert_eq!(builds.len(), if wanted { 2 } else { 1 });
    assert!(!builds.last().unwrap().subgroups());
    assert!(!builds.last().unwrap().matrix_tiles());
}

fn skip(e: gpu::GpuError) {
    // CI sets GLAM_REQUIRE_GPU, so a missing driver fails there instead of skipping.
    assert!(
        std::env::var_os("GLAM_REQUIRE_GPU").is_none(),
        "GLAM_REQUIRE_GPU is set but there is no GPU adapter: {e}"
    );
    eprintln!("skipped: {e} (install a Vulkan driver, e.g. Debian's mesa-vulkan-drivers)");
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
    let build = match (gpu.subgroups(), gpu.matrix_tiles()) {
        (true, true) => "subgroups, matrix tiles",
        (true, false) => "subgroups",
        _ => "workgroup",
    };
    println!("{op} [{build}]: rel err {err:.2e}");
    assert!(err <= tol, "{op}: rel err {err:.2e} > {tol:e}");
}

/// f32 kernels against the CPU: relative error at most 1e-5.
const TOL: f64 = 1e-5;

#[test]
fn linear_matches_cpu() {
    for gpu in builds() {
        // Thin (m <= 8, split-K), tiled with vec4 loads (K % 4 == 0: whole interior tiles, edge
        // tiles, a last partial K slice) and tiled with masked scalar loads (any K).
        for &(m, n, k, with_bias) in &[
            (1, 1, 1, false),
            (7, 13, 5, true),
            (3, 1024, 96, true),
            (8, 1000, 256, true),
            (5, 77, 99, true),
            (9, 77, 100, false),
            (128, 128, 64, true),
            (130, 257, 64, false),
            (200, 300, 132, true),
            (65, 33, 129, true),
            (70, 70, 30, false),
        ] {
            let x = uniform(1, "x", m * k, 1.0);
            let w = uniform(2, "w", n * k, 0.5);
            let bias = uniform(3, "b", n, 1.0);
            let mut want = vec![0.0f32; m * n];
            let weight = glam_engine::tensor::Weight::from_f32("w", &[n, k], &w);
            cpu::matmul::linear(&x, m, &weight, with_bias.then_some(&bias[..]), &mut want);
            let (gx, gb) = (gpu.upload(&x), gpu.upload(&bias));
            let w32 = GpuWeight::upload(&gpu, &w, n, k, WeightStorage::F32);
            let y = gpu.upload_guarded(&vec![0.0; m * n], GUARD);
            gpu::matmul::linear(&gpu, &gx, m, &w32, with_bias.then_some(&gb), &y);
            check(
                &gpu,
                &format!("linear(m={m}, n={n}, k={k}, bias={with_bias})"),
                &y,
                &want,
                TOL,
            );
            // f16 weights: against the product with f32 weights, 1e-3 (f16 keeps 11 bits; on
            // matrix tiles the activations are rounded to f16 too).
            if gpu.has_f16() {
                let w16 = GpuWeight::upload(&gpu, &w, n, k, WeightStorage::F16);
                let y16 = gpu.upload_guarded(&vec![0.0; m * n], GUARD);
                gpu::matmul::linear(&gpu, &gx, m, &w16, with_bias.then_some(&gb), &y16);
                check(
                    &gpu,
                    &format!("linear_f16(m={m}, n={n}, k={k}, bias={with_bias})"),
                    &y16,
                    &want,
                    1e-3,
                );
            }
        }
    }
}

/// A device whose storage-binding limit is lowered to 64 KiB takes weights of up to 400 KB in
/// blocks of output rows, one dispatch each (a multiple of the tile per block, or fewer rows
/// where a row is long); the same bound as in one piece.
#[test]
fn linear_with_weights_split_across_bindings_matches_cpu() {
    let limit = 64 << 10;
    let gpu = match Gpu::with_max_binding(true, limit) {
        Ok(g) => g,
        Err(e) => return skip(e),
    };
    assert_eq!(
        gpu.max_binding(),
        limit,
        "the device took the lowered limit"
    );
    for &(m, n, k) in &[(13, 1000, 100), (5, 700, 97), (1, 7, 9000)] {
        let x = uniform(4, "x", m * k, 1.0);
        let w = uniform(5, "w", n * k, 0.5);
        let bias = uniform(6, "b", n, 1.0);
        let mut want = vec![0.0f32; m * n];
        let weight = glam_engine::tensor::Weight::from_f32("w", &[n, k], &w);
        cpu::matmul::linear(&x, m, &weight, Some(&bias[..]), &mut want);
        let (gx, gb) = (gpu.upload(&x), gpu.upload(&bias));
        let mut storages = vec![(WeightStorage::F32, TOL)];
        if gpu.has_f16() {
            storages.push((WeightStorage::F16, 1e-3));
        }
        for (storage, tol) in storages {
            let gw = GpuWeight::upload(&gpu, &w, n, k, storage);
            assert!(
                gw.blocks.len() > 1,
                "n={n}, k={k}: the weight was not split"
            );
            let y = gpu.upload_guarded(&vec![0.0; m * n], GUARD);
            gpu::matmul::linear(&gpu, &gx, m, &gw, Some(&gb), &y);
            let op = format!(
                "linear({storage:?}, m={m}, n={n}, k={k}) in {} blocks",
                gw.blocks.len()
            );
            check(&gpu, &op, &y, &want, tol);
        }
    }
    // An activation past the limit is not split here: its dispatch is refused with the sizes.
    let (m, n, k) = (70, 1000, 100);
    let gw = GpuWeight::upload(&gpu, &uniform(7, "w", n * k, 0.5), n, k, WeightStorage::F32);
    let (x, y) = (gpu.upload(&uniform(8, "x", m * k, 1.0)), gpu.output(m * n));
    gpu::matmul::linear(&gpu, &x, m, &gw, None, &y);
    let err = gpu
        .download(&y)
        .expect_err("a binding over the limit")
        .to_string();
    assert!(
        err.contains("binding 4 is a tensor of 70000 values")
            && err.contains("limit of 65536 bytes"),
        "{err}"
    );
}

#[test]
fn rms_norm_matches_cpu() {
    for gpu in builds() {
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

        for kind in [
            cpu::activation::Gelu::Tanh,
            cpu::activation::Gelu::Erf,
            cpu::activation::Gelu::Quick,
        ] {
            let mut want = a.clone();
            cpu::activation::gelu_inplace(&mut want, kind);
            let ga = gpu.upload_guarded(&a, GUARD);
            gpu::activation::gelu(&gpu, &ga, kind);
            check(&gpu, &format!("gelu({kind:?}, n={n})"), &ga, &want, TOL);
        }
    }
}

#[test]
fn attention_matches_cpu() {
    for gpu in builds() {
        // (batch, queries, keys, heads, kv_heads, d, causal).
        for &(batch, seq, keys, heads, kv, d, causal) in &[
            (1, 1, 1, 2, 1, 8, true),
            (2, 65, 65, 4, 2, 16, true),
            (1, 130, 130, 3, 3, 24, true),
            (1, 70, 70, 4, 2, 256, true),
            // Blocks of 8 queries cut short, K slices of 32 features cut short.
            (2, 7, 7, 2, 2, 40, true),
            (3, 33, 33, 8, 2, 100, true),
            // An encoder's attention over all keys, and a probe of one query reading many.
            (2, 50, 50, 4, 4, 32, false),
            (3, 1, 97, 2, 2, 64, false),
        ] {
            let q = uniform(9, "q", batch * seq * heads * d, 1.0);
            let k = uniform(10, "k", batch * keys * kv * d, 1.0);
            let v = uniform(11, "v", batch * keys * kv * d, 1.0);
            // Left padding on the first sequence, right padding on the last.
            let padded = |i: usize| {
                (i < keys && i % keys < keys / 5)
                    || (batch > 1 && i / keys == batch - 1 && i % keys + 3 >= keys)
            };
            let valid: Vec<bool> = (0..batch * keys).map(|i| !padded(i)).collect();
            let dims = if causal {
                cpu::attention::AttentionDims::causal(batch, seq, heads, kv, d)
            } else {
                cpu::attention::AttentionDims::full(batch, seq, keys, heads, kv, d)
            };
            let scale = (d as f32).powf(-0.5);
            let mut want = vec![0.0f32; q.len()];
            cpu::attention::attention(&q, &k, &v, Some(&valid), dims, scale, &mut want);
            let mask: Vec<u32> = valid.iter().map(|&b| u32::from(b)).collect();
            let out = gpu.upload_guarded(&vec![0.0; q.len()], GUARD);
            gpu::attention::attention(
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
                &format!("attention(batch={batch}, seq={seq}, keys={keys}, heads={heads}, kv={kv}, d={d}, causal={causal})"),
                &out,
                &want,
                TOL,
            );
        }
    }
}

#[test]
fn conv_matches_cpu() {
    let Some(gpu) = device() else { return };
    for &(batch, seq, ch, kernel) in &[(1, 1, 3, 4), (2, 37, 19, 4), (1, 130, 300, 3)] {
        let x = uniform(12, "x", batch * seq * ch, 1.0);
        let w = uniform(13, "w", ch * kernel, 1.0);
        let mut want = vec![0.0f32; x.len()];
        for (xs, os) in x.chunks(seq * ch).zip(want.chunks_mut(seq * ch)) {
            cpu::conv::causal_conv1d_silu(xs, ch, &w, kernel, os);
        }
        let out = gpu.upload_guarded(&vec![0.0; x.len()], GUARD);
        gpu::conv::causal_conv1d_silu(
            &gpu,
            &gpu.upload(&x),
            seq,
            ch,
            &gpu.upload(&w),
            kernel,
            &out,
        );
        check(
            &gpu,
            &format!("conv(batch={batch}, seq={seq}, ch={ch}, k={kernel})"),
            &out,
            &want,
            TOL,
        );
    }
}

#[test]
fn gated_and_l2_norms_match_cpu() {
    for gpu in builds() {
        // Rows shorter than the workgroup, one head at Qwen3.5's sizes, and longer than two passes.
        for &(rows, dim) in &[(70, 24), (300, 128), (3, 333)] {
            let x = uniform(14, "x", rows * dim, 3.0);
            let z = uniform(15, "z", rows * dim, 4.0);
            let w = uniform(16, "w", dim, 1.0);
            let mut want = x.clone();
            cpu::norm::gated_rms_norm(&mut want, &z, &w, 1e-6);
            let gx = gpu.upload_guarded(&x, GUARD);
            gpu::norm::gated_rms_norm(&gpu, &gx, &gpu.upload(&z), &gpu.upload(&w), 1e-6);
            check(
                &gpu,
                &format!("gated_rms_norm(rows={rows}, dim={dim})"),
                &gx,
                &want,
                TOL,
            );
        }
        let rows = 70;

        // Groups of 16 columns 5.. of rows 100 wide: 2 groups scaled by 0.25, then 3 by 1.
        let (stride, first, d, groups) = (100, 5, 16, 5);
        let m = uniform(17, "m", rows * stride, 2.0);
        let mut want = m.clone();
        for r in 0..rows {
            for g in 0..groups {
                let s = r * stride + first + g * d;
                cpu::norm::l2_norm(&mut want[s..s + d], d, 1e-6, if g < 2 { 0.25 } else { 1.0 });
            }
        }
        let gm = gpu.upload_guarded(&m, GUARD);
        let spec = gpu::norm::L2Groups {
            rows,
            stride,
            first,
            dim: d,
            groups,
            split: 2,
            scale_a: 0.25,
            scale_b: 1.0,
        };
        gpu::norm::l2_norm(&gpu, &gm, spec, 1e-6);
        check(
            &gpu,
            "l2_norm(rows=70, stride=100, dim=16, groups=5)",
            &gm,
            &want,
            TOL,
        );
    }
}

#[test]
fn split_heads_and_gates_match_closed_form() {
    let Some(gpu) = device() else { return };
    let (rows, heads, d) = (9, 3, 5);
    let src = uniform(18, "src", rows * heads * 2 * d, 1.0);
    let (q, gate) = (
        gpu.upload_guarded(&vec![0.0; rows * heads * d], GUARD),
        gpu.upload_guarded(&vec![0.0; rows * heads * d], GUARD),
    );
    gpu::attention::split_heads(&gpu, &gpu.upload(&src), d, &q, &gate);
    let pick = |off: usize| -> Vec<f32> {
        src.chunks(2 * d)
            .flat_map(|h| h[off..off + d].to_vec())
            .collect()
    };
    check(&gpu, "split_heads q", &q, &pick(0), 0.0);
    check(&gpu, "split_heads gate", &gate, &pick(d), 0.0);

    let (n_rows, nv) = (50, 4);
    let b = uniform(19, "b", n_rows * nv, 8.0);
    let a = uniform(20, "a", n_rows * nv, 30.0); // softplus on both sides of its threshold of 20
    let dt = uniform(21, "dt", nv, 1.0);
    let neg_a: Vec<f32> = uniform(22, "A", nv, 2.0).iter().map(|x| -x.exp()).collect();
    let softplus = |x: f64| if x > 20.0 { x } else { x.exp().ln_1p() };
    let want_beta: Vec<f32> = b
        .iter()
        .map(|&x| (1.0 / (1.0 + (-f64::from(x)).exp())) as f32)
        .collect();
    let want_g: Vec<f32> = a
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            (f64::from(neg_a[i % nv]) * softplus(f64::from(x) + f64::from(dt[i % nv]))) as f32
        })
        .collect();
    let (gb, gg) = (
        gpu.upload_guarded(&b, GUARD),
        gpu.upload_guarded(&vec![0.0; a.len()], GUARD),
    );
    gpu::delta_rule::gates(
        &gpu,
        &gb,
        &gpu.upload(&a),
        &gpu.upload(&dt),
        &gpu.upload(&neg_a),
        &gg,
    );
    check(&gpu, "delta gates beta", &gb, &want_beta, TOL);
    check(&gpu, "delta gates g", &gg, &want_g, TOL);
}

#[test]
fn delta_rule_prefill_and_read_match_cpu() {
    use cpu::delta_rule::{chunked, read, HeadDims, HeadInputs};
    let Some(gpu) = device() else { return };
    for &(batch, seq, nk, nv, dk, dv) in &[
        (1, 1, 1, 1, 8, 8),
        (2, 70, 2, 4, 16, 24),
        (3, 64, 2, 2, 33, 13),
        (2, 200, 1, 3, 40, 20),
        (1, 150, 1, 2, 128, 128),
    ] {
        let layout = gpu::delta_rule::DeltaLayout { nk, nv, dk, dv };
        let conv_dim = 2 * nk * dk + nv * dv;
        let mut mixed = uniform(23, "mixed", batch * seq * conv_dim, 1.0);
        for row in mixed.chunks_mut(conv_dim) {
            for g in 0..2 * nk {
                cpu::norm::l2_norm(
                    &mut row[g * dk..(g + 1) * dk],
                    dk,
                    1e-6,
                    if g < nk { (dk as f32).powf(-0.5) } else { 1.0 },
                );
            }
        }
        let g: Vec<f32> = uniform(24, "g", batch * seq * nv, 1.0)
            .iter()
            .map(|u| -2.0 * (u + 1.0))
            .collect();
        let beta: Vec<f32> = uniform(25, "beta", batch * seq * nv, 1.0)
            .iter()
            .map(|u| 0.5 + 0.49 * u)
            .collect();
        // The CPU reference per (sequence, head) on gathered columns.
        let col = |src: &[f32],
                   width: usize,
                   off: usize,
                   n: usize,
                   rows: std::ops::Range<usize>|
         -> Vec<f32> {
            rows.flat_map(|r| src[r * width + off..r * width + off + n].to_vec())
                .collect()
        };
        let (mut want_out, mut want_state) = (
            vec![0.0f32; batch * seq * nv * dv],
            vec![0.0f32; batch * nv * dk * dv],
        );
        for b in 0..batch {
            for h in 0..nv {
                let kh = h / (nv / nk);
                let rows = b * seq..(b + 1) * seq;
                let (q, k) = (
                    col(&mixed, conv_dim, kh * dk, dk, rows.clone()),
                    col(&mixed, conv_dim, nk * dk + kh * dk, dk, rows.clone()),
                );
                let v = col(&mixed, conv_dim, 2 * nk * dk + h * dv, dv, rows.clone());
                let (gh, bh) = (
                    col(&g, nv, h, 1, rows.clone()),
                    col(&beta, nv, h, 1, rows.clone()),
                );
                let x = HeadInputs {
                    q: &q,
                    k: &k,
                    v: &v,
                    g: &gh,
                    beta: &bh,
                };
                let s = &mut want_state[(b * nv + h) * dk * dv..(b * nv + h + 1) * dk * dv];
                let mut o = vec![0.0f32; seq * dv];
                chunked(&x, HeadDims { seq, dk, dv }, s, &mut o);
                for (t, orow) in o.chunks(dv).enumerate() {
                    let off = ((b * seq + t) * nv + h) * dv;
                    want_out[off..off + dv].copy_from_slice(orow);
                }
            }
        }
        let (gm, ggg, gbeta) = (gpu.upload(&mixed), gpu.upload(&g), gpu.upload(&beta));
        let state = gpu.upload_guarded(&vec![0.0; want_state.len()], GUARD);
        let out = gpu.upload_guarded(&vec![0.0; want_out.len()], GUARD);
        gpu::delta_rule::prefill(&gpu, &gm, &ggg, &gbeta, layout, batch, seq, &state, &out)
            .unwrap();
        let name = format!(
            "delta_rule prefill(batch={batch}, seq={seq}, nk={nk}, nv={nv}, dk={dk}, dv={dv})"
        );
        check(&gpu, &format!("{name} out"), &out, &want_out, TOL);
        check(&gpu, &format!("{name} state"), &state, &want_state, TOL);

        // Read: the first sequence's tokens as M independent queries against sequence 0's state.
        let m = seq;
        let mut want_read = vec![0.0f32; m * nv * dv];
        for h in 0..nv {
            let kh = h / (nv / nk);
            let (q, k) = (
                col(&mixed, conv_dim, kh * dk, dk, 0..m),
                col(&mixed, conv_dim, nk * dk + kh * dk, dk, 0..m),
            );
            let v = col(&mixed, conv_dim, 2 * nk * dk + h * dv, dv, 0..m);
            let (gh, bh) = (col(&g, nv, h, 1, 0..m), col(&beta, nv, h, 1, 0..m));
            let mut o = vec![0.0f32; m * dv];
            read(
                &HeadInputs {
                    q: &q,
                    k: &k,
                    v: &v,
                    g: &gh,
                    beta: &bh,
                },
                HeadDims { seq: m, dk, dv },
                &want_state[h * dk * dv..(h + 1) * dk * dv],
                &mut o,
            );
            for (t, orow) in o.chunks(dv).enumerate() {
                want_read[(t * nv + h) * dv..(t * nv + h + 1) * dv].copy_from_slice(orow);
            }
        }
        let s0 = gpu.upload(&want_state[..nv * dk * dv]);
        let rout = gpu.upload_guarded(&vec![0.0; want_read.len()], GUARD);
        gpu::delta_rule::read(&gpu, &gm, &ggg, &gbeta, layout, m, &s0, &rout).unwrap();
        check(
            &gpu,
            &format!("delta_rule read(m={m}, nk={nk}, nv={nv}, dk={dk}, dv={dv})"),
            &rout,
            &want_read,
            TOL,
        );
    }
}

#[test]
fn query_reads_match_cpu() {
    for gpu in builds() {
        for &(m, t, heads, kv, d) in &[(1, 1, 2, 1, 8), (7, 70, 4, 2, 16), (65, 130, 3, 3, 256)] {
            let q = uniform(26, "q", m * heads * d, 1.0);
            let k = uniform(27, "k", m * kv * d, 1.0);
            let v = uniform(28, "v", m * kv * d, 1.0);
            let (ck, cv) = (
                uniform(29, "ck", t * kv * d, 1.0),
                uniform(30, "cv", t * kv * d, 1.0),
            );
            let dims = cpu::attention::ReadDims {
                queries: m,
                context: t,
                heads,
                kv_heads: kv,
                head_dim: d,
            };
            let scale = (d as f32).powf(-0.5);
            let mut want = vec![0.0f32; q.len()];
            cpu::attention::attention_read(&q, &k, &v, &ck, &cv, dims, scale, &mut want);
            let out = gpu.upload_guarded(&vec![0.0; q.len()], GUARD);
            let up = |x: &[f32]| gpu.upload(x);
            gpu::attention::attention_read(
                &gpu,
                &up(&q),
                &up(&k),
                &up(&v),
                &up(&ck),
                &up(&cv),
                dims,
                scale,
                &out,
            )
            .unwrap();
            check(
                &gpu,
                &format!("attention_read(m={m}, context={t}, heads={heads}, kv={kv}, d={d})"),
                &out,
                &want,
                TOL,
            );
        }
        let (m, ch, kernel) = (9, 37, 4);
        let window = uniform(31, "win", (kernel - 1) * ch, 1.0);
        let x = uniform(32, "x", m * ch, 1.0);
        let w = uniform(33, "w", ch * kernel, 1.0);
        let want = cpu::conv::causal_conv1d_silu_read(&window, &x, ch, &w, kernel);
        let out = gpu.upload_guarded(&vec![0.0; m * ch], GUARD);
        gpu::conv::causal_conv1d_silu_read(
            &gpu,
            &gpu.upload(&window),
            &gpu.upload(&x),
            ch,
            &gpu.upload(&w),
            kernel,
            &out,
        );
        check(
            &gpu,
            &format!("conv_read(m={m}, ch={ch}, k={kernel})"),
            &out,
            &want,
            TOL,
        );
    }
}

#[test]
fn silu_and_layer_norm_match_cpu() {
    let Some(gpu) = device() else { return };
    let x = uniform(34, "x", 1000, 6.0);
    let mut want = x.clone();
    cpu::activation::silu_inplace(&mut want);
    let gx = gpu.upload_guarded(&x, GUARD);
    gpu::activation::silu(&gpu, &gx);
    check(&gpu, "silu(n=1000)", &gx, &want, TOL);
    for &(rows, dim) in &[(1, 5), (70, 32), (3, 1024)] {
        let x: Vec<f32> = uniform(35, "x", rows * dim, 2.0)
            .iter()
            .map(|v| v + 3.0)
            .collect();
        let (w, b) = (uniform(36, "w", dim, 1.0), uniform(37, "b", dim, 1.0));
        let mut want = x.clone();
        cpu::norm::layer_norm(&mut want, &w, &b, 1e-5);
        let gx = gpu.upload_guarded(&x, GUARD);
        gpu::norm::layer_norm(&gpu, &gx, &gpu.upload(&w), &gpu.upload(&b), 1e-5);
        check(
            &gpu,
            &format!("layer_norm(rows={rows}, dim={dim})"),
            &gx,
            &want,
            TOL,
        );
    }
}

#[test]
fn voxel_fusion_matches_cpu() {
    use glam_engine::memory::Fusion;
    use glam_engine::perception::Cloud;
    let Some(gpu) = device() else { return };
    let (n, d_f) = (5000, 13);
    // Points in a 1 m cube at 0.1 m voxels: many points per voxel, some voxels with one.
    let coords = uniform(38, "p", n * 3, 0.5);
    let points: Vec<[f32; 3]> = coords.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    let features = uniform(39, "f", n * d_f, 1.0);
    let mut cpu = Fusion::new(0.1, d_f);
    cpu.add_cloud(&Cloud {
        origins: vec![[0.0; 3]; n],
        points: points.clone(),
        features: features.clone(),
        skipped: 0,
    })
    .unwrap();
    let seg = cpu.segments(&points);
    let want = cpu.sums;
    let out = gpu.upload_guarded(&vec![0.0; want.len()], GUARD);
    gpu::fusion::fuse_segments(
        &gpu,
        &gpu.upload(&features),
        d_f,
        &gpu.upload_u32(&seg.order),
        &gpu.upload_u32(&seg.offsets),
        &out,
    );
    check(
        &gpu,
        &format!(
            "voxel_fusion(points={n}, voxels={}, d_f={d_f})",
            seg.keys.len()
        ),
        &out,
        &want,
        TOL,
    );
}

#[test]
fn more_dispatches_than_uniform_slots_between_read_backs() {
    let Some(gpu) = device() else { return };
    // 5000 recorded adds, each with its own uniforms, before one read-back.
    let n = 300;
    let a = gpu.upload_guarded(&vec![0.0; n], GUARD);
    let ones = gpu.upload(&vec![1.0; n]);
    for _ in 0..5000 {
        gpu::activation::add(&gpu, &a, &ones);
    }
    check(&gpu, "add x 5000", &a, &vec![5000.0; n], 0.0);
}

/// The memory of an expert's walk through a hard home, its features fused on the GPU
/// (`Memory::fuse_on`), against the same walk fused on the CPU: the same voxels with the same
/// counts, updates and last sightings (so the same occupancy), and features within 1e-5. The
/// features come on a grid of 4 x 4 pixel patches, so that runs of pixels share a feature (the
/// CPU adds a run as one product, the kernel point by point).
#[test]
fn a_memory_fused_on_the_gpu_is_the_cpus_to_rounding() {
    use glam_engine::memory::{Memory, MemoryConfig};
    use glam_engine::perception::Perception;
    use glam_engine::robot::Environment;
    use glam_engine::sim::{
        expert_action, generate, Homes, SimConfig, Simulator, Split, SyntheticFeatures,
    };
    let Some(gpu) = device() else { return };
    let gpu = std::sync::Arc::new(gpu);
    let ep = generate(Split::Val, Homes::Hard, 1, 11, 0.88).remove(0);
    let mut sim = Simulator::new(SimConfig::default());
    let mut obs = sim.reset(&ep).unwrap();
    let perception = || {
        let mut service = SyntheticFeatures::new(32, 4);
        service.set_scene(sim.scene().unwrap());
        Perception {
            service: Box::new(service),
            max_range: sim.config.rig.max_depth,
            mask_stride: 4,
        }
    };
    let (mut on_cpu, mut on_gpu) = (perception(), perception());
    let mut cpu = Memory::new(&MemoryConfig::default(), 32);
    let mut fused = Memory::new(&MemoryConfig::default(), 32);
    fused.fuse_on(gpu);
    for step in 0..12u64 {
        on_cpu
            .update(&mut cpu, &obs, step, &mut Default::default())
            .unwrap();
        on_gpu
            .update(&mut fused, &obs, step, &mut Default::default())
            .unwrap();
        obs = sim.step(expert_action(&sim)).unwrap();
    }
    assert_eq!(cpu.voxels.len(), fused.voxels.len(), "voxels");
    let mut worst = 0.0f64;
    for (k, v) in cpu.voxels.iter() {
        let g = fused
            .voxels
            .get(*k)
            .unwrap_or_else(|| panic!("voxel {k:?} missing"));
        assert_eq!(
            (v.count, v.hit_updates, v.free_updates, v.last_seen),
            (g.count, g.hit_updates, g.free_updates, g.last_seen),
            "voxel {k:?}"
        );
        assert_eq!(v.feature.len(), g.feature.len(), "voxel {k:?}");
        let norm = v
            .feature
            .iter()
            .map(|x| f64::from(*x).powi(2))
            .sum::<f64>()
            .sqrt();
        let diff = v
            .feature
            .iter()
            .zip(&g.feature)
            .map(|(a, b)| f64::from(a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        worst = worst.max(diff / norm.max(1e-12));
    }
    assert!(cpu.voxels.len() > 1000, "{} voxels", cpu.voxels.len());
    println!(
        "{} voxels, worst feature error {worst:.2e}",
        cpu.voxels.len()
    );
    assert!(worst < 1e-5, "worst relative feature error {worst:.2e}");
}

/// The cooperative-matrix GEMM runs only where the adapter has matrix tiles (not on the software
/// driver; the hardware check runs `linear_matches_cpu` on it). Here it is compiled to SPIR-V as
/// the Vulkan backend would, so that a kernel that does not build fails on every machine.
#[test]
fn cooperative_matrix_gemm_compiles_to_spirv() {
    let source = include_str!("../shaders/matmul_coop.wgsl");
    let module = naga::front::wgsl::parse_str(source).expect("matmul_coop.wgsl parses");
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .expect("matmul_coop.wgsl validates");
    let spirv = naga::back::spv::write_vec(&module, &info, &Default::default(), None)
        .expect("matmul_coop.wgsl compiles to SPIR-V");
    assert!(!spirv.is_empty());
}
