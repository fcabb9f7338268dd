//! A linear layer's product on the CPU at the row counts of query reads, the encoders' steps and
//! the backbones' prefills: `x · wᵀ` straight into the row-major output, against
//! `cpu::matmul::linear`, which up to 512 rows takes `w · xᵀ` and transposes it into place.
//! Median of 20 runs each, ms, on the machine's threads.
//!
//! `cargo bench --bench linear`

use std::time::Instant;

use glam_engine::backend::cpu::matmul::{linear, matmul, Mat};
use glam_engine::tensor::random::uniform;
use glam_engine::tensor::Weight;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time(mut f: impl FnMut()) -> f64 {
    f();
    median(
        (0..20)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect(),
    )
}

fn main() {
    println!("| rows | in | out | x · wᵀ, ms | linear, ms | x · wᵀ / linear |");
    println!("|---|---|---|---|---|---|");
    for &(m, k, n) in &[
        (4, 1024, 1024),
        (64, 1024, 3584),
        (64, 3584, 1024),
        (200, 768, 3072),
        (200, 3072, 768),
        (512, 1024, 3584),
        (512, 3584, 1024),
        (784, 768, 3072),
        (784, 3072, 768),
        (1024, 1024, 3584),
    ] {
        let x = uniform(1, "x", m * k, 1.0);
        let wv = uniform(2, "w", n * k, 0.2);
        let w = Weight::from_f32("w", &[n, k], &wv);
        let mut y = vec![0.0f32; m * n];
        let straight = time(|| {
            matmul(
                m,
                n,
                k,
                Mat::rows(&x, k),
                Mat::transposed(&wv, k),
                &mut y,
                n,
                false,
                true,
            )
        });
        let shipped = time(|| linear(&x, m, &w, None, &mut y));
        println!(
            "| {m} | {k} | {n} | {straight:.2} | {shipped:.2} | {:.2} |",
            straight / shipped
        );
    }
}
