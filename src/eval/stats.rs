//! Paired statistics for two agents on the same episodes: the exact McNemar test on their
//! discordant successes, and a paired bootstrap interval of a per-episode difference.

use crate::sim::Estimate;
use crate::tensor::random::SplitMix;

/// Resamples of the paired bootstrap.
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;

/// The two-sided exact McNemar p-value for `b` episodes only the first agent succeeds in and
/// `c` only the second does: under "neither is better" each discordant episode goes either way
/// with probability 1/2, so `p = min(1, 2 P[Binomial(b + c, 1/2) <= min(b, c)])`.
pub fn mcnemar_exact(b: usize, c: usize) -> f64 {
    let n = b + c;
    if n == 0 {
        return 1.0;
    }
    // log C(n, k) summed in logs, so that thousands of episodes do not overflow.
    let ln_half_n = n as f64 * 0.5f64.ln();
    let mut ln_choose = 0.0f64;
    let mut tail = 0.0f64;
    for k in 0..=b.min(c) {
        if k > 0 {
            ln_choose += ((n - k + 1) as f64).ln() - (k as f64).ln();
        }
        tail += (ln_choose + ln_half_n).exp();
    }
    (2.0 * tail).min(1.0)
}

/// The mean of `values` (per-episode differences) with a paired bootstrap 95% interval: the
/// 2.5th and 97.5th percentiles of the mean over `resamples` resamples of the episodes with
/// replacement, drawn from `seed` (so a run is reproducible).
pub fn bootstrap_mean(values: &[f32], resamples: usize, seed: u64) -> Estimate {
    let n = values.len();
    if n == 0 {
        return Estimate::of(values);
    }
    let mean = values.iter().map(|&v| f64::from(v)).sum::<f64>() / n as f64;
    let mut rng = SplitMix::named(seed, "paired bootstrap");
    let mut means: Vec<f64> = (0..resamples.max(1))
        .map(|_| (0..n).map(|_| f64::from(values[rng.below(n)])).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let at = |q: f64| means[((q * means.len() as f64) as usize).min(means.len() - 1)] as f32;
    Estimate {
        mean: mean as f32,
        ci95: [at(0.025), at(0.975)],
    }
}
