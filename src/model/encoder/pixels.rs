//! RGB frames as the vision tower's input: resized to its square input by bilinear sampling of
//! the whole frame (no crop: every pixel of a view must map to a patch), rescaled to [0, 1] and
//! normalised per channel with the processor's mean and std.

use std::path::Path;

use crate::model::fields::{read_json, Fields};
use crate::model::ModelError;

use super::config::EncoderFamily;

/// The per-channel normalisation of `preprocessor_config.json` (`image_mean`, `image_std`).
#[derive(Clone, Debug, PartialEq)]
pub struct Normalisation {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
}

impl Normalisation {
    /// The family's published values: SigLIP 0.5 / 0.5, CLIP OpenAI's.
    pub fn of(family: EncoderFamily, channels: usize) -> Self {
        let (mean, std) = match family {
            EncoderFamily::Siglip => ([0.5f32; 3], [0.5f32; 3]),
            EncoderFamily::Clip => (
                [0.481_454_66, 0.457_827_5, 0.408_210_73],
                [0.268_629_54, 0.261_302_6, 0.275_777_1],
            ),
        };
        Self {
            mean: mean.iter().cycle().take(channels).copied().collect(),
            std: std.iter().cycle().take(channels).copied().collect(),
        }
    }

    /// From `dir/preprocessor_config.json` where it is, else the family's.
    pub fn from_dir(
        dir: &Path,
        family: EncoderFamily,
        channels: usize,
    ) -> Result<Self, ModelError> {
        let path = dir.join("preprocessor_config.json");
        let mut n = Self::of(family, channels);
        if !path.exists() {
            return Ok(n);
        }
        let json = read_json(&path)?;
        let f = Fields {
            path: &path,
            prefix: "",
            obj: &json,
        };
        for (field, out) in [("image_mean", &mut n.mean), ("image_std", &mut n.std)] {
            let Some(v) = f.get(field) else { continue };
            let values: Option<Vec<f32>> = v
                .as_array()
                .map(|a| a.iter().map(|x| x.as_f64().map(|x| x as f32)).collect())
                .unwrap_or(None);
            match values {
                Some(vals) if vals.len() == channels && vals.iter().all(|x| x.is_finite()) => {
                    *out = vals
                }
                _ => {
                    return Err(f.err(
                        field,
                        format!("expected {channels} finite numbers, found {v}"),
                    ))
                }
            }
        }
        if n.std.iter().any(|&s| s <= 0.0) {
            return Err(f.err("image_std", "every value must be positive"));
        }
        Ok(n)
    }

    /// `rgb [height, width, 3]` bytes as `[3, size, size]` normalised values.
    pub fn pixels(
        &self,
        rgb: &[u8],
        height: usize,
        width: usize,
        size: usize,
    ) -> Result<Vec<f32>, String> {
        let c = self.mean.len();
        if height == 0 || width == 0 || rgb.len() != height * width * c {
            return Err(format!(
                "{} bytes, expected {height} x {width} x {c}",
                rgb.len()
            ));
        }
        let mut out = vec![0.0f32; c * size * size];
        // Half-pixel centres, as PyTorch's `interpolate(align_corners=False)`.
        let source = |i: usize, n: usize| {
            let x = ((i as f32 + 0.5) * n as f32 / size as f32 - 0.5).max(0.0);
            let lo = (x as usize).min(n - 1);
            (lo, (lo + 1).min(n - 1), x - lo as f32)
        };
        for y in 0..size {
            let (y0, y1, fy) = source(y, height);
            for x in 0..size {
                let (x0, x1, fx) = source(x, width);
                for ch in 0..c {
                    let at = |yy: usize, xx: usize| f32::from(rgb[(yy * width + xx) * c + ch]);
                    let top = at(y0, x0) * (1.0 - fx) + at(y0, x1) * fx;
                    let bottom = at(y1, x0) * (1.0 - fx) + at(y1, x1) * fx;
                    let v = (top * (1.0 - fy) + bottom * fy) / 255.0;
                    out[(ch * size + y) * size + x] = (v - self.mean[ch]) / self.std[ch];
                }
            }
        }
        Ok(out)
    }
}
