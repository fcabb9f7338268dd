//! Encoder settings read from a Hugging Face `config.json` as published: `siglip` (SigLIP, and
//! the fixed-resolution SigLIP 2 checkpoints, which are `siglip` files) and `clip`. Fields that
//! are absent take `transformers`' defaults for the family, as its loader does.

use std::path::Path;

use serde_json::Value;

use crate::backend::cpu::activation::Gelu;
use crate::model::fields::{read_json, Fields};
use crate::model::ModelError;

/// The encoder families; they differ in the image embedding's head, the text tower's mask and
/// pooling, and the MLPs' activation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EncoderFamily {
    /// Patch tokens only, post-norm, an attention-pooling head; a text tower over every token,
    /// pooled at the last; sigmoid-trained, so no projection.
    Siglip,
    /// A class token and pre-norm; a causal text tower pooled at the end-of-text token; linear
    /// projections into the shared space.
    Clip,
}

/// One transformer encoder stack.
#[derive(Clone, Debug, PartialEq)]
pub struct TowerConfig {
    pub hidden_size: usize,
    pub intermediate_size: usize,
    pub num_hidden_layers: usize,
    pub num_attention_heads: usize,
    pub layer_norm_eps: f64,
    pub act: Gelu,
}

impl TowerConfig {
    pub fn head_dim(&self) -> usize {
        self.hidden_size / self.num_attention_heads
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct VisionConfig {
    pub tower: TowerConfig,
    pub num_channels: usize,
    pub image_size: usize,
    pub patch_size: usize,
}

impl VisionConfig {
    /// Patches along each side of the image.
    pub fn grid(&self) -> usize {
        self.image_size / self.patch_size
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct TextConfig {
    pub tower: TowerConfig,
    pub vocab_size: usize,
    pub max_position_embeddings: usize,
    pub pad_token_id: usize,
    pub eos_token_id: usize,
}

/// Everything the encoder needs from `config.json`.
#[derive(Clone, Debug, PartialEq)]
pub struct EncoderConfig {
    pub family: EncoderFamily,
    pub vision: VisionConfig,
    pub text: TextConfig,
    /// Dimensions of the shared image-text space.
    pub embed_dim: usize,
}

/// `transformers`' defaults of one family's sub-config.
#[derive(Clone, Copy)]
struct Defaults {
    hidden: usize,
    intermediate: usize,
    layers: usize,
    heads: usize,
    eps: f64,
    act: &'static str,
}

impl EncoderConfig {
    pub fn from_file(path: &Path) -> Result<Self, ModelError> {
        Self::from_json(&read_json(path)?, path)
    }

    /// Parses a `config.json` document; `path` is used in error messages.
    pub fn from_json(json: &Value, path: &Path) -> Result<Self, ModelError> {
        let top = Fields {
            path,
            prefix: "",
            obj: json,
        };
        let family =
            match top.str_or("model_type", "")? {
                "siglip" => EncoderFamily::Siglip,
                "clip" => EncoderFamily::Clip,
                "siglip2" => return Err(top.err(
                    "model_type",
                    "siglip2 (NaFlex, variable resolution) is not supported; the fixed-resolution \
                     SigLIP 2 checkpoints are 'siglip' files",
                )),
                other => {
                    return Err(ModelError::UnknownModelType {
                        path: path.to_path_buf(),
                        found: other.to_string(),
                        expected: "siglip or clip",
                    })
                }
            };
        let empty = Value::Object(Default::default());
        let sub = |name: &'static str, prefix: &'static str| -> Result<Fields, ModelError> {
            match json.get(name) {
                None => Ok(Fields {
                    path,
                    prefix,
                    obj: &empty,
                }),
                Some(v) if v.is_object() => Ok(Fields {
                    path,
                    prefix,
                    obj: v,
                }),
                Some(v) => Err(top.err(name, format!("expected an object, found {v}"))),
            }
        };
        let (vf, tf) = (
            sub("vision_config", "vision_config.")?,
            sub("text_config", "text_config.")?,
        );
        let (vd, td) = match family {
            EncoderFamily::Siglip => {
                let d = Defaults {
                    hidden: 768,
                    intermediate: 3072,
                    layers: 12,
                    heads: 12,
                    eps: 1e-6,
                    act: "gelu_pytorch_tanh",
                };
                (d, d)
            }
            EncoderFamily::Clip => (
                Defaults {
                    hidden: 768,
                    intermediate: 3072,
                    layers: 12,
                    heads: 12,
                    eps: 1e-5,
                    act: "quick_gelu",
                },
                Defaults {
                    hidden: 512,
                    intermediate: 2048,
                    layers: 12,
                    heads: 8,
                    eps: 1e-5,
                    act: "quick_gelu",
                },
            ),
        };
        let vision = VisionConfig {
            tower: tower(&vf, &vd)?,
            num_channels: vf.usize_or("num_channels", 3)?,
            image_size: vf.usize_or("image_size", 224)?,
            patch_size: vf.usize_or(
                "patch_size",
                match family {
                    EncoderFamily::Siglip => 16,
                    EncoderFamily::Clip => 32,
                },
            )?,
        };
        if !vision.image_size.is_multiple_of(vision.patch_size) {
            return Err(vf.err(
                "patch_size",
                format!(
                    "{} does not divide image_size = {}",
                    vision.patch_size, vision.image_size
                ),
            ));
        }
        let text = TextConfig {
            tower: tower(&tf, &td)?,
            vocab_size: tf.usize_or(
                "vocab_size",
                match family {
                    EncoderFamily::Siglip => 32000,
                    EncoderFamily::Clip => 49408,
                },
            )?,
            max_position_embeddings: tf.usize_or(
                "max_position_embeddings",
                match family {
                    EncoderFamily::Siglip => 64,
                    EncoderFamily::Clip => 77,
                },
            )?,
            pad_token_id: token_id(&tf, "pad_token_id", 1)?,
            eos_token_id: token_id(&tf, "eos_token_id", 49407)?,
        };
        let embed_dim = match family {
            EncoderFamily::Siglip => {
                if !vf.bool_or("vision_use_head", true)? {
                    return Err(vf.err(
                        "vision_use_head",
                        "false: the image embedding needs the attention-pooling head",
                    ));
                }
                let d = tf.usize_or("projection_size", text.tower.hidden_size)?;
                if d != vision.tower.hidden_size {
                    return Err(tf.err(
                        "projection_size",
                        format!(
                            "{d}: the text embedding must be as wide as the image embedding \
                             (vision_config.hidden_size = {})",
                            vision.tower.hidden_size
                        ),
                    ));
                }
                d
            }
            EncoderFamily::Clip => top.usize_or("projection_dim", 512)?,
        };
        Ok(Self {
            family,
            vision,
            text,
            embed_dim,
        })
    }
}

fn tower(f: &Fields, d: &Defaults) -> Result<TowerConfig, ModelError> {
    let hidden_size = f.usize_or("hidden_size", d.hidden)?;
    let num_attention_heads = f.usize_or("num_attention_heads", d.heads)?;
    if !hidden_size.is_multiple_of(num_attention_heads) {
        return Err(f.err(
            "num_attention_heads",
            format!("{num_attention_heads} does not divide hidden_size = {hidden_size}"),
        ));
    }
    let act = match f.str_or("hidden_act", d.act)? {
        "gelu_pytorch_tanh" | "gelu_new" => Gelu::Tanh,
        "gelu" => Gelu::Erf,
        "quick_gelu" => Gelu::Quick,
        other => {
            return Err(f.err(
                "hidden_act",
                format!("'{other}' is not supported (expected gelu_pytorch_tanh, gelu_new, gelu or quick_gelu)"),
            ))
        }
    };
    let layer_norm_eps = f.f64_or("layer_norm_eps", Some(d.eps))?;
    if !(layer_norm_eps.is_finite() && layer_norm_eps > 0.0) {
        return Err(f.err(
            "layer_norm_eps",
            format!("{layer_norm_eps}: expected a positive number"),
        ));
    }
    Ok(TowerConfig {
        hidden_size,
        intermediate_size: f.usize_or("intermediate_size", d.intermediate)?,
        num_hidden_layers: f.usize_or("num_hidden_layers", d.layers)?,
        num_attention_heads,
        layer_norm_eps,
        act,
    })
}

/// A token id (0 allowed, unlike the sizes).
fn token_id(f: &Fields, field: &str, default: usize) -> Result<usize, ModelError> {
    match f.get(field) {
        None => Ok(default),
        Some(v) => v
            .as_u64()
            .map(|n| n as usize)
            .ok_or_else(|| f.err(field, format!("expected a token id, found {v}"))),
    }
}
