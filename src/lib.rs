//! GLaM engine: a Rust inference engine for GLaM, a goal-conditioned latent world model over a
//! robot's spatial memory, built on Qwen3 / Qwen3.5 backbones.

pub mod alloc;
pub mod backend;
pub mod cli;
pub mod data;
pub mod eval;
pub mod memory;
pub mod model;
pub mod nav;
pub mod perception;
pub(crate) mod picture;
pub mod planner;
pub mod robot;
pub mod sim;
pub mod tensor;
pub mod tokens;
