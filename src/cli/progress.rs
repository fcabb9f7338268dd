//! What a long command shows and reports: its progress bar, and the quantiles of its timings.

use indicatif::{ProgressBar, ProgressStyle};

/// A progress bar of `n` items, labelled `what`.
pub(crate) fn bar(n: usize, what: &str) -> ProgressBar {
    let b = ProgressBar::new(n as u64);
    b.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {msg} ({eta})")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    b.set_prefix(what.to_string());
    b
}

/// The `p` quantile of sorted values (0.5: the median).
pub(crate) fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}
