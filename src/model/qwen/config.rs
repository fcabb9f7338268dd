//! Backbone settings read from a Hugging Face `config.json`, as-is: `qwen3`, `qwen3_5` (with a
//! nested `text_config`) and `qwen3_5_text`. Settings the engine does not implement fail here,
//! naming the field, so the layers never branch on them.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::model::fields::{read_json, Fields};
use crate::model::ModelError;

/// The backbone families; they differ in norms, attention gating and mixers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    /// Every layer full attention; RMSNorm `w * x_hat`.
    Qwen3,
    /// Gated DeltaNet and gated attention layers; RMSNorm `(1 + w) * x_hat`.
    Qwen3_5,
}

/// The token mixer of one layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayerKind {
    FullAttention,
    LinearAttention,
}

/// Sizes of the Gated DeltaNet layers.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearAttentionConfig {
    pub conv_kernel: usize,
    pub key_head_dim: usize,
    pub value_head_dim: usize,
    pub num_key_heads: usize,
    pub num_value_heads: usize,
}

/// Everything the backbone needs from `config.json`, under the Hugging Face names.
#[derive(Clone, Debug, PartialEq)]
pub struct BackboneConfig {
    pub family: Family,
    pub model_type: String,
    pub vocab_size: usize,
    pub hidden_size: usize,
    pub intermediate_size: usize,
    pub num_hidden_layers: usize,
    pub num_attention_heads: usize,
    pub num_key_value_heads: usize,
    pub head_dim: usize,
    pub rms_norm_eps: f64,
    pub rope_theta: f64,
    pub partial_rotary_factor: f64,
    /// Multi-section RoPE split of the rotary frequencies over three position rows.
    pub mrope_section: Option<[usize; 3]>,
    pub attention_bias: bool,
    pub tie_word_embeddings: bool,
    pub layer_types: Vec<LayerKind>,
    pub linear: Option<LinearAttentionConfig>,
    /// The longest sequence the model takes, where config.json says.
    pub max_position_embeddings: Option<usize>,
}

impl BackboneConfig {
    /// Reads `config.json` from a file.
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
        let model_type = top.str_or("model_type", "")?.to_string();
        let (family, fields) = match model_type.as_str() {
            "qwen3" => (Family::Qwen3, top),
            "qwen3_5_text" => (Family::Qwen3_5, top),
            "qwen3_5" => {
                let text = json
                    .get("text_config")
                    .filter(|v| v.is_object())
                    .ok_or_else(|| top.err("text_config", "missing (expected an object)"))?;
                (
                    Family::Qwen3_5,
                    Fields {
                        path,
                        prefix: "text_config.",
                        obj: text,
                    },
                )
            }
            other => {
                return Err(ModelError::UnknownModelType {
                    path: path.to_path_buf(),
                    found: other.to_string(),
                    expected: "qwen3, qwen3_5 or qwen3_5_text",
                })
            }
        };
        let f = &fields;
        let act = f.str_or("hidden_act", "silu")?;
        if act != "silu" {
            return Err(f.err(
                "hidden_act",
                format!("'{act}' is not supported (expected silu)"),
            ));
        }
        if f.bool_or("use_sliding_window", false)? {
            return Err(f.err(
                "use_sliding_window",
                "sliding-window attention is not supported",
            ));
        }
        let hidden_size = f.usize("hidden_size")?;
        let num_attention_heads = f.usize("num_attention_heads")?;
        let num_key_value_heads = f.usize("num_key_value_heads")?;
        if num_attention_heads % num_key_value_heads != 0 {
            return Err(f.err(
                "num_key_value_heads",
                format!("{num_key_value_heads} does not divide num_attention_heads = {num_attention_heads}"),
            ));
        }
        let head_dim = match f.get("head_dim") {
            None => hidden_size / num_attention_heads,
            Some(_) => f.usize("head_dim")?,
        };
        let num_hidden_layers = f.usize("num_hidden_layers")?;

        // RoPE settings live in `rope_parameters` (transformers 5) or at the top (older files).
        let rope_obj = f.get("rope_parameters").or_else(|| f.get("rope_scaling"));
        let rope_prefix = format!("{}rope_parameters.", f.prefix);
        let rope = rope_obj.map(|obj| Fields {
            path,
            prefix: &rope_prefix,
            obj,
        });
        let from_rope = |field: &str| rope.as_ref().and_then(|r| r.get(field).map(|_| r));
        let rope_type = match from_rope("rope_type") {
            Some(r) => r.str_or("rope_type", "default")?.to_string(),
            None => "default".to_string(),
        };
        if rope_type != "default" {
            return Err(f.err(
                "rope_parameters.rope_type",
                format!("'{rope_type}' is not supported (expected default)"),
            ));
        }
        let rope_theta = match from_rope("rope_theta") {
            Some(r) => r.f64_or("rope_theta", None)?,
            None => f.f64_or("rope_theta", None)?,
        };
        if !(rope_theta.is_finite() && rope_theta > 0.0) {
            return Err(f.err(
                "rope_theta",
                format!("{rope_theta}: must be a positive number"),
            ));
        }
        let default_partial = if family == Family::Qwen3_5 { 0.25 } else { 1.0 };
        let partial_rotary_factor = match from_rope("partial_rotary_factor") {
            Some(r) => r.f64_or("partial_rotary_factor", None)?,
            None => f.f64_or("partial_rotary_factor", Some(default_partial))?,
        };
        let rot_dim = (head_dim as f64 * partial_rotary_factor) as usize;
        let valid_rotary = partial_rotary_factor > 0.0
            && partial_rotary_factor <= 1.0
            && rot_dim.is_multiple_of(2)
            && rot_dim > 0;
        if !valid_rotary {
            return Err(f.err(
                "partial_rotary_factor",
                format!("{partial_rotary_factor} x head_dim {head_dim} must give an even rotary width in 2..={head_dim}"),
            ));
        }
        let mrope_section = match family {
            Family::Qwen3 => None,
            Family::Qwen3_5 => Some(match from_rope("mrope_section") {
                Some(r) => check_sections(parse_sections(r, "mrope_section")?, rot_dim)
                    .map_err(|e| r.err("mrope_section", e))?,
                None => [11, 11, 10],
            }),
        };

        let layer_types = parse_layer_types(f, family, num_hidden_layers)?;
        let linear = if layer_types.contains(&LayerKind::LinearAttention) {
            let lin = LinearAttentionConfig {
                conv_kernel: f.usize("linear_conv_kernel_dim")?,
                key_head_dim: f.usize("linear_key_head_dim")?,
                value_head_dim: f.usize("linear_value_head_dim")?,
                num_key_heads: f.usize("linear_num_key_heads")?,
                num_value_heads: f.usize("linear_num_value_heads")?,
            };
            if !lin.num_value_heads.is_multiple_of(lin.num_key_heads) {
                return Err(f.err(
                    "linear_num_value_heads",
                    format!(
                        "{} is not a multiple of linear_num_key_heads = {}",
                        lin.num_value_heads, lin.num_key_heads
                    ),
                ));
            }
            Some(lin)
        } else {
            None
        };
        // A nested config may carry tie_word_embeddings at either level; the text level wins.
        let tie_default = top.bool_or("tie_word_embeddings", false)?;
        Ok(Self {
            family,
            model_type,
            vocab_size: f.usize("vocab_size")?,
            hidden_size,
            intermediate_size: f.usize("intermediate_size")?,
            num_hidden_layers,
            num_attention_heads,
            num_key_value_heads,
            head_dim,
            rms_norm_eps: f.f64_or("rms_norm_eps", None)?,
            rope_theta,
            partial_rotary_factor,
            mrope_section,
            attention_bias: f.bool_or("attention_bias", false)?,
            tie_word_embeddings: f.bool_or("tie_word_embeddings", tie_default)?,
            layer_types,
            linear,
            max_position_embeddings: match f.get("max_position_embeddings") {
                None => None,
                Some(_) => Some(f.usize("max_position_embeddings")?),
            },
        })
    }

    /// Features per head that RoPE rotates.
    pub fn rotary_dim(&self) -> usize {
        (self.head_dim as f64 * self.partial_rotary_factor) as usize
    }

    /// The offset of the RMSNorm scale: `w * x_hat` (0) or `(1 + w) * x_hat` (1).
    pub fn norm_offset(&self) -> f32 {
        match self.family {
            Family::Qwen3 => 0.0,
            Family::Qwen3_5 => 1.0,
        }
    }
}

/// RoPE sections, each at most the `rot_dim / 2` frequencies they share out.
pub(crate) fn check_sections(s: [usize; 3], rot_dim: usize) -> Result<[usize; 3], String> {
    match s.iter().all(|&n| n <= rot_dim / 2) {
        true => Ok(s),
        false => Err(format!(
            "{s:?}: each section is at most the {} rotary frequencies",
            rot_dim / 2
        )),
    }
}

fn parse_sections(r: &Fields, field: &str) -> Result<[usize; 3], ModelError> {
    let v = r.get(field).ok_or_else(|| r.err(field, "missing"))?;
    let arr: Option<Vec<usize>> = v.as_array().map(|a| {
        a.iter()
            .filter_map(|x| x.as_u64().map(|n| n as usize))
            .collect()
    });
    match arr {
        Some(a) if a.len() == 3 && v.as_array().is_some_and(|x| x.len() == 3) => {
            Ok([a[0], a[1], a[2]])
        }
        _ => Err(r.err(
            field,
            format!("expected three non-negative integers, found {v}"),
        )),
    }
}

fn parse_layer_types(
    f: &Fields,
    family: Family,
    layers: usize,
) -> Result<Vec<LayerKind>, ModelError> {
    let Some(v) = f.get("layer_types") else {
        return Ok(match family {
            Family::Qwen3 => vec![LayerKind::FullAttention; layers],
            Family::Qwen3_5 => {
                let interval = match f.get("full_attention_interval") {
                    None => 4,
                    Some(_) => f.usize("full_attention_interval")?,
                };
                (0..layers)
                    .map(|i| {
                        if (i + 1) % interval == 0 {
                            LayerKind::FullAttention
                        } else {
                            LayerKind::LinearAttention
                        }
                    })
                    .collect()
            }
        });
    };
    let arr = v
        .as_array()
        .ok_or_else(|| f.err("layer_types", format!("expected a list, found {v}")))?;
    if arr.len() != layers {
        return Err(f.err(
            "layer_types",
            format!(
                "has {} entries, expected num_hidden_layers = {layers}",
                arr.len()
            ),
        ));
    }
    arr.iter()
        .enumerate()
        .map(|(i, t)| match (t.as_str(), family) {
            (Some("full_attention"), _) => Ok(LayerKind::FullAttention),
            (Some("linear_attention"), Family::Qwen3_5) => Ok(LayerKind::LinearAttention),
            _ => Err(f.err(
                &format!("layer_types[{i}]"),
                format!(
                    "{t} is not supported (expected full_attention{})",
                    if family == Family::Qwen3_5 {
                        " or linear_attention"
                    } else {
                        ""
                    }
                ),
            )),
        })
        .collect()
}

/// The `config.json` of a model directory.
pub(crate) fn config_path(dir: &Path) -> PathBuf {
    dir.join("config.json")
}
