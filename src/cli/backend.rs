//! Where a command computes: the backend chosen on the command line, the CPU's precision,
//! and the GPU's profile.

use crate::backend::cpu::Precision;

/// Where a command computes.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum BackendChoice {
    Cpu,
    Gpu,
    /// The GPU when one is usable, else the CPU.
    Auto,
}

/// The backend a command runs on, as chosen.
pub(crate) enum Selected {
    Cpu,
    Gpu(std::sync::Arc<crate::backend::gpu::Gpu>),
}

pub(super) static PROFILE: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(false);
/// `--precision`, set once before the command runs.
pub(super) static PRECISION: std::sync::OnceLock<Precision> = std::sync::OnceLock::new();

pub(crate) fn precision() -> Precision {
    PRECISION.get().copied().unwrap_or_default()
}

/// A backbone loaded for the CPU, at `--precision`.
pub(crate) fn at_precision(model: crate::model::Backbone) -> crate::model::Backbone {
    match precision() {
        Precision::F32 => model,
        p => model.at_precision(p),
    }
}

impl Selected {
    /// Puts `glam` on the selected GPU. Under `auto` a failure of the GPU later is recorded on
    /// stderr and the model goes on on the CPU.
    pub(crate) fn place(&self, glam: &mut crate::model::Glam, choice: BackendChoice) {
        if precision() != Precision::F32 {
            glam.set_precision(precision());
        }
        if let Selected::Gpu(g) = self {
            glam.use_gpu(g.clone());
            if matches!(choice, BackendChoice::Auto) {
                glam.fall_back_to_cpu();
            }
        }
    }

    /// With `--profile`, the table of GPU time per op, most expensive first.
    pub(crate) fn report(&self) {
        if !PROFILE.load(std::sync::atomic::Ordering::Relaxed) {
            return;
        }
        let Selected::Gpu(g) = self else {
            return eprintln!("--profile: nothing to report on the CPU backend (it times GPU ops)");
        };
        let (rows, unmeasured) = g.profile();
        let total: f64 = rows.iter().map(|r| r.total_ms).sum();
        println!("\n| op | GPU time | share | dispatches | per dispatch |\n|---|---|---|---|---|");
        for r in &rows {
            println!(
                "| {} | {:.3} ms | {:.1}% | {} | {:.1} us |",
                r.op,
                r.total_ms,
                100.0 * r.total_ms / total.max(f64::MIN_POSITIVE),
                r.dispatches,
                1e3 * r.total_ms / r.dispatches.max(1) as f64
            );
        }
        println!("| total | {total:.3} ms | | | |");
        if unmeasured > 0 {
            println!("({unmeasured} dispatches past the query capacity went unmeasured)");
        }
    }
}

/// `cpu`; `gpu` (any adapter, software ones included); or `auto`: a hardware adapter if there is
/// one, else the CPU. Says which in one line on stderr.
pub(crate) fn select_backend(
    choice: BackendChoice,
) -> Result<Selected, Box<dyn std::error::Error>> {
    use crate::backend::gpu::Gpu;
    let gpu = |g: Gpu| -> Result<Selected, Box<dyn std::error::Error>> {
        eprintln!(
            "backend: gpu ({}, {}, {}, {} weights)",
            g.adapter.name,
            g.adapter.backend,
            g.adapter.device_type,
            if g.f16_weights() { "f16" } else { "f32" }
        );
        if PROFILE.load(std::sync::atomic::Ordering::Relaxed) {
            g.enable_profiling()?;
        }
        Ok(Selected::Gpu(std::sync::Arc::new(g)))
    };
    let cpu = |why: String| {
        let products = match precision() {
            Precision::F32 => "",
            Precision::Bf16 => ", bf16 products on the f32 GEMM",
        };
        eprintln!(
            "backend: cpu ({why}{} threads{products})",
            rayon::current_num_threads()
        );
        Ok(Selected::Cpu)
    };
    match (choice, precision()) {
        (BackendChoice::Cpu, _) => cpu(String::new()),
        (BackendChoice::Gpu, Precision::Bf16) => {
            Err("--precision bf16 is a CPU path: use --backend cpu (the GPU computes in f32, with f16 or f32 weights)".into())
        }
        (BackendChoice::Auto, Precision::Bf16) => cpu("--precision bf16; ".into()),
        (BackendChoice::Gpu, _) => gpu(Gpu::new(true).map_err(|e| format!("--backend gpu: {e}"))?),
        (BackendChoice::Auto, _) => match Gpu::new(false) {
            Ok(g) => gpu(g),
            Err(e) => cpu(format!("{e}; ")),
        },
    }
}
