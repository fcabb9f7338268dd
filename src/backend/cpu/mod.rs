//! The CPU path: multi-threaded (rayon) f32 kernels, one file per op family.

pub mod activation;
pub mod attention;
pub mod conv;
pub mod delta_rule;
pub mod embedding;
pub mod matmul;
pub mod norm;
mod ops;
pub mod rope;

pub use matmul::Precision;
pub use ops::Cpu;
