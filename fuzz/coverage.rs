//! Edge coverage for the fuzzer, from SanitizerCoverage's inline 8-bit counters. rustc's stable
//! `-C passes=sancov-module` instruments every crate of a build that asks for it
//! (scripts/fuzz_coverage.sh), and each instrumented module hands its counters to
//! `__sanitizer_cov_8bit_counters_init` before `main`. In a build without the flags nothing
//! registers, and the fuzzer runs without coverage.

use std::sync::atomic::{AtomicUsize, Ordering};

/// Modules (one per codegen unit) whose counters can be registered.
const MODULES: usize = 1 << 14;

static STARTS: [AtomicUsize; MODULES] = [const { AtomicUsize::new(0) }; MODULES];
static ENDS: [AtomicUsize; MODULES] = [const { AtomicUsize::new(0) }; MODULES];
static REGISTERED: AtomicUsize = AtomicUsize::new(0);

/// Called by the instrumentation, once per module, before `main`: no allocation here.
#[no_mangle]
pub extern "C" fn __sanitizer_cov_8bit_counters_init(start: *mut u8, end: *mut u8) {
    let i = REGISTERED.fetch_add(1, Ordering::Relaxed);
    if i < MODULES {
        STARTS[i].store(start as usize, Ordering::Relaxed);
        ENDS[i].store(end as usize, Ordering::Relaxed);
    }
}

/// The edges seen so far, over every registered counter.
pub struct Coverage {
    counters: Vec<&'static mut [u8]>,
    seen: Vec<Vec<bool>>,
    pub edges: usize,
}

impl Coverage {
    /// `None` in a build without the instrumentation.
    pub fn new() -> Option<Self> {
        let n = REGISTERED.load(Ordering::Relaxed).min(MODULES);
        let counters: Vec<&'static mut [u8]> = (0..n)
            .filter_map(|i| {
                let (s, e) = (
                    STARTS[i].load(Ordering::Relaxed),
                    ENDS[i].load(Ordering::Relaxed),
                );
                // SAFETY: the instrumentation gave [s, e) as this module's counters, which live
                // as long as the program. Only the instrumented code writes them, while a run is
                // in progress; they are read and cleared here between runs.
                (e > s).then(|| unsafe { std::slice::from_raw_parts_mut(s as *mut u8, e - s) })
            })
            .collect();
        if counters.is_empty() {
            return None;
        }
        let seen = counters.iter().map(|c| vec![false; c.len()]).collect();
        Some(Self {
            counters,
            seen,
            edges: 0,
        })
    }

    /// Counters the build has, over all modules.
    pub fn size(&self) -> usize {
        self.counters.iter().map(|c| c.len()).sum()
    }

    /// The edges hit since the last call that were not seen before, in order; clears the
    /// counters but marks nothing seen (see [`Coverage::confirm`]).
    pub fn unseen(&mut self) -> Vec<(usize, usize)> {
        let mut out = vec![];
        for (m, (c, seen)) in self.counters.iter_mut().zip(&self.seen).enumerate() {
            for (i, (v, s)) in c.iter_mut().zip(seen).enumerate() {
                if *v != 0 {
                    if !*s {
                        out.push((m, i));
                    }
                    *v = 0;
                }
            }
        }
        out
    }

    /// Marks `edges` (from [`Coverage::unseen`]) seen; returns how many were new.
    pub fn confirm(&mut self, edges: &[(usize, usize)]) -> usize {
        let mut new = 0;
        for &(m, i) in edges {
            if !self.seen[m][i] {
                self.seen[m][i] = true;
                new += 1;
            }
        }
        self.edges += new;
        new
    }

    /// Folds the counters of the runs since the last call into the edges seen and clears them;
    /// returns how many edges were new.
    pub fn take(&mut self) -> usize {
        let new = self.unseen();
        self.confirm(&new)
    }
}
