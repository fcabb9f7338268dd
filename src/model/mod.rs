//! Models: the Hugging Face configs, the Qwen3 / Qwen3.5 backbone, and (later) GLaM on top.

mod attention;
mod backbone;
mod config;
mod cost;
mod error;
mod gated_deltanet;
mod input;
mod linear;
mod mlp;
mod norm;
mod weights;

pub use backbone::{Backbone, BackboneOutput, ContextCache};
pub use config::{BackboneConfig, Family, LayerKind, LinearAttentionConfig};
pub use error::ModelError;
pub use input::{BackboneInput, Tokens};
pub use weights::Weights;
