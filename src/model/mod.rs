//! Models: the Qwen3 / Qwen3.5 backbones (`qwen/`) and GLaM on top (`glam/`), each written once
//! over `backend::Backend` (the CPU by default, a GPU with `Backbone::on`); `linear.rs` is the
//! layer both use, `weights.rs` how checkpoint tensors are found.

mod encoder;
mod error;
mod fields;
mod glam;
mod linear;
mod qwen;
mod weights;

pub use encoder::{
    Encoder, EncoderConfig, EncoderFamily, EncoderFeatures, FeatureSource, ImageOutput,
    Normalisation, SharedEncoder, TextConfig, TextOutput, TowerConfig, VisionConfig,
};
pub use error::ModelError;
pub use glam::{
    masked_mse, Glam, GlamBatch, GlamConfig, GlamContext, GlamOutput, GoalTokenizer, Prediction,
    Sample, Scores, Targets, WaypointCoder, READ_QUERIES,
};
pub use qwen::{
    Backbone, BackboneConfig, BackboneInput, BackboneOutput, ContextCache, Family, LayerKind,
    LinearAttentionConfig, Tokens,
};
pub use weights::Weights;
