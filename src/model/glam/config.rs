//! `glam.json`: the GLaM settings of a model directory (docs/glam-model.md).

use std::path::Path;

use serde::Deserialize;

use crate::model::ModelError;
use crate::tokens::lod::HistoryLayout;
use crate::tokens::TokenPolicy;

/// The most values one sample's map input or future targets may hold (1 GiB of f32).
const MAX_SAMPLE_VALUES: usize = 1 << 28;

/// GLaM sizes, scales and policies, under the names of `glam.json`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GlamConfig {
    /// Map feature width `D_f`.
    pub d_f: usize,
    /// Map tokens per history step `N`.
    pub n: usize,
    /// History steps `H`.
    pub h: usize,
    /// Horizon steps `F`.
    pub f: usize,
    /// Default number of visual queries per horizon step (inputs may ask any number).
    pub q: usize,
    /// Waypoint latent width `D_w`.
    pub d_w: usize,
    /// Hidden width of the waypoint encoder and decoder `d_a`.
    pub d_a: usize,
    /// Waypoint translation scales, metres.
    pub s_x: f32,
    pub s_y: f32,
    pub lambda_v: f32,
    pub lambda_w: f32,
    /// Metres per side of a map token's voxel, the unit of its coordinates. Model directories
    /// written before it had its own name call it `voxel_size`.
    #[serde(alias = "voxel_size")]
    pub token_size: f32,
    /// Largest accepted absolute voxel coordinate.
    pub max_abs_coord: i32,
    /// Multi-section RoPE split; required for a `qwen3` backbone.
    #[serde(default)]
    pub mrope_section: Option<[usize; 3]>,
    /// 1: map tokens are token voxels; 2: cells of the multi-resolution cut, each with its
    /// level and kind (docs/glam-model.md, "Map tokens, version 2").
    pub token_order_version: u32,
    /// Version 2's coarsest level: a map token's level is 0 ..= `levels`.
    #[serde(default)]
    pub levels: Option<u8>,
    /// Version 2's history steps: each the cut of its map (the default), or the cut now and
    /// the older steps' nearest token voxels.
    #[serde(default)]
    pub history_layout: Option<HistoryLayout>,
}

/// Kinds of version-2 map tokens (surface, frontier).
pub const TOKEN_KINDS: usize = 2;

/// The most levels a version-2 model may have (cells up to `token_size * 2^16`).
const MAX_LEVELS: u8 = 16;

impl GlamConfig {
    /// The one-hot channels `map_in` takes after a token's feature: its level (`levels + 1`)
    /// and its kind ([`TOKEN_KINDS`]) in version 2, none in version 1.
    pub fn cell_channels(&self) -> usize {
        self.levels.map_or(0, |l| usize::from(l) + 1 + TOKEN_KINDS)
    }

    /// The map tokens the model takes.
    pub fn token_policy(&self) -> TokenPolicy {
        match self.levels {
            None => TokenPolicy::Nearest,
            Some(levels) => TokenPolicy::Cut {
                levels,
                layout: self.history_layout.unwrap_or_default(),
            },
        }
    }

    pub fn from_file(path: &Path) -> Result<Self, ModelError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| crate::tensor::TensorError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        let cfg: Self = serde_json::from_str(&text).map_err(|e| ModelError::Config {
            path: path.to_path_buf(),
            field: "glam.json".into(),
            reason: e.to_string(),
        })?;
        let err = |field: &str, reason: String| ModelError::Config {
            path: path.to_path_buf(),
            field: field.into(),
            reason,
        };
        match (cfg.token_order_version, cfg.levels) {
            (1, Some(_)) => {
                return Err(err(
                    "levels",
                    "is for token_order_version 2; version 1 has none".into(),
                ))
            }
            (1, None) if cfg.history_layout.is_some() => {
                return Err(err(
                    "history_layout",
                    "is for token_order_version 2; version 1 has none".into(),
                ))
            }
            (1, None) => {}
            (2, Some(l)) if l <= MAX_LEVELS => {}
            (2, l) => {
                return Err(err(
                    "levels",
                    format!("token_order_version 2 needs levels 0..={MAX_LEVELS}, found {l:?}"),
                ))
            }
            (v, _) => {
                return Err(err(
                    "token_order_version",
                    format!("{v} is not supported (expected 1 or 2)"),
                ))
            }
        }
        for (field, v) in [
            ("d_f", cfg.d_f),
            ("n", cfg.n),
            ("h", cfg.h),
            ("f", cfg.f),
            ("q", cfg.q),
            ("d_w", cfg.d_w),
            ("d_a", cfg.d_a),
        ] {
            if v == 0 || v > crate::model::fields::MAX_SIZE {
                return Err(err(
                    field,
                    format!(
                        "must be a positive integer up to {}, found {v}",
                        crate::model::fields::MAX_SIZE
                    ),
                ));
            }
        }
        // One sample's map input and its future targets are allocated whole.
        for (field, v) in [
            ("h * n * d_f", cfg.h * cfg.n * cfg.d_f),
            ("f * q * d_f", cfg.f * cfg.q * cfg.d_f),
        ] {
            if v > MAX_SAMPLE_VALUES {
                return Err(err(
                    field,
                    format!("{v} values per sample, more than {MAX_SAMPLE_VALUES}"),
                ));
            }
        }
        for (field, v) in [
            ("s_x", cfg.s_x),
            ("s_y", cfg.s_y),
            ("token_size", cfg.token_size),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(err(field, format!("must be a positive number, found {v}")));
            }
        }
        for (field, v) in [("lambda_v", cfg.lambda_v), ("lambda_w", cfg.lambda_w)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(err(
                    field,
                    format!("must be a number 0 or above, found {v}"),
                ));
            }
        }
        if cfg.max_abs_coord <= 0 {
            return Err(err(
                "max_abs_coord",
                format!("must be positive, found {}", cfg.max_abs_coord),
            ));
        }
        Ok(cfg)
    }
}
