//! The Qwen3 and Qwen3.5 text backbones: the Hugging Face config, the layers (full attention,
//! Gated DeltaNet, the SwiGLU MLP, RMSNorm), the decoder stack with its context cache and query
//! reading, inputs and the FLOPs of a forward.

mod attention;
mod backbone;
mod config;
mod context;
mod cost;
mod gated_deltanet;
mod input;
mod mlp;
mod norm;

pub use backbone::{Backbone, BackboneOutput, ContextCache};
pub(crate) use config::check_sections;
pub use config::{BackboneConfig, Family, LayerKind, LinearAttentionConfig};
pub use input::{BackboneInput, Tokens};
