//! The GPU path on `wgpu`: one WGSL kernel per op in `shaders/`, each with its host dispatch in
//! the file of the same family name as on the CPU. Every kernel is checked against the CPU
//! reference (`tests/gpu_ops.rs`).

pub mod activation;
pub mod attention;
pub mod conv;
pub mod delta_rule;
mod device;
pub mod fusion;
pub mod matmul;
pub mod norm;
mod ops;
mod profile;
pub mod rope;

pub use device::{adapters, AdapterSummary, Gpu, GpuBuffer, GpuError, GpuStats, GUARD_WORD};
pub use profile::OpTime;
