//! Models: the Hugging Face configs, the Qwen3 / Qwen3.5 backbone, and GLaM on top, each
//! written once over `backend::Backend` (the CPU by default, a GPU with `Backbone::on`).

mod attention;
mod backbone;
mod config;
mod cost;
mod error;
mod gated_deltanet;
mod glam;
mod glam_config;
mod glam_heads;
mod glam_io;
mod input;
mod linear;
mod loss;
mod mlp;
mod norm;
mod tokenizer;
mod waypoint;
mod weights;

pub use backbone::{Backbone, BackboneOutput, ContextCache};
pub use config::{BackboneConfig, Family, LayerKind, LinearAttentionConfig};
pub use error::ModelError;
pub use glam::{select_tokens, Glam, GlamContext, Prediction, Sample, READ_QUERIES};
pub use glam_config::GlamConfig;
pub use glam_io::{GlamBatch, GlamOutput};
pub use input::{BackboneInput, Tokens};
pub use loss::{masked_mse, Scores, Targets};
pub use waypoint::WaypointCoder;
pub use weights::Weights;
