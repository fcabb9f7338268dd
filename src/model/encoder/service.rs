//! The encoder as the robot's feature service: each observation's views through the vision
//! tower in one batch, the patch grid resampled to the feature map the memory takes, and the
//! goal through the text tower, both in the encoder's image-text space.

use std::path::PathBuf;
use std::sync::Arc;

use crate::backend::gpu::Gpu;
use crate::backend::{Backend, Cpu};
use crate::model::ModelError;
use crate::robot::{CameraFrame, FeatureError, FeatureMap, FeatureService};

use super::{Encoder, EncoderFamily, ImageOutput};

/// Where an agent's visual features come from: `synthetic` (the built-in simulator's feature
/// service of the episode's scene) or a vision-language encoder's checkpoint, `siglip:DIR`
/// (SigLIP and SigLIP 2) or `clip:DIR`.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum FeatureSource {
    #[default]
    Synthetic,
    Encoder {
        family: EncoderFamily,
        dir: PathBuf,
    },
}

impl std::fmt::Display for FeatureSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Synthetic => write!(f, "synthetic"),
            Self::Encoder { family, dir } => {
                let name = match family {
                    EncoderFamily::Siglip => "siglip",
                    EncoderFamily::Clip => "clip",
                };
                write!(f, "{name}:{}", dir.display())
            }
        }
    }
}

// As its text: a recording's map config names the features its map was made with.
impl serde::Serialize for FeatureSource {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_string())
    }
}

impl<'de> serde::Deserialize<'de> for FeatureSource {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        Self::parse(&text).map_err(serde::de::Error::custom)
    }
}

impl FeatureSource {
    /// `synthetic`, `siglip:DIR` or `clip:DIR`.
    pub fn parse(s: &str) -> Result<Self, String> {
        if s == "synthetic" {
            return Ok(Self::Synthetic);
        }
        let bad = || format!("{s:?}: expected synthetic, siglip:DIR or clip:DIR");
        let (family, dir) = s.split_once(':').ok_or_else(bad)?;
        let family = match family {
            "siglip" => EncoderFamily::Siglip,
            "clip" => EncoderFamily::Clip,
            _ => return Err(bad()),
        };
        if dir.is_empty() {
            return Err(bad());
        }
        Ok(Self::Encoder {
            family,
            dir: PathBuf::from(dir),
        })
    }
}

/// An encoder loaded once, on the CPU or a GPU, shared by every agent that uses it.
#[derive(Clone)]
pub enum SharedEncoder {
    Cpu(Arc<Encoder<Cpu>>),
    Gpu(Arc<Encoder<Gpu>>),
}

impl SharedEncoder {
    /// The checkpoint in `dir`, which must be of `family` where one is asked for, on `gpu`
    /// where given, else on `cpu`.
    pub fn load(
        family: Option<EncoderFamily>,
        dir: &std::path::Path,
        gpu: Option<Arc<Gpu>>,
        cpu: Cpu,
    ) -> Result<Self, ModelError> {
        let encoder = Encoder::load(dir)?;
        if let Some(family) = family.filter(|&f| f != encoder.config.family) {
            return Err(ModelError::Config {
                path: dir.join("config.json"),
                field: "model_type".into(),
                reason: format!(
                    "a {:?} checkpoint, where {family:?} was asked for",
                    encoder.config.family
                ),
            });
        }
        Ok(match gpu {
            Some(g) => Self::Gpu(Arc::new(encoder.on(g))),
            None => Self::Cpu(Arc::new(encoder.on(Arc::new(cpu)))),
        })
    }

    /// The checkpoint in `dir` on the CPU at f32, loaded once per process and shared: the
    /// encoder of a recording's map, which its recorder and every reader rebuild alike.
    pub fn cached_cpu(family: EncoderFamily, dir: &std::path::Path) -> Result<Self, ModelError> {
        type Cache = std::sync::Mutex<std::collections::HashMap<(PathBuf, bool), SharedEncoder>>;
        static CACHE: std::sync::OnceLock<Cache> = std::sync::OnceLock::new();
        let key = (dir.to_path_buf(), family == EncoderFamily::Clip);
        // Loaded under the lock: recordings read in parallel share one copy.
        let mut cache = CACHE
            .get_or_init(Default::default)
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        if let Some(e) = cache.get(&key) {
            return Ok(e.clone());
        }
        let e = Self::load(Some(family), dir, None, Cpu::default())?;
        cache.insert(key, e.clone());
        Ok(e)
    }

    pub fn config(&self) -> &super::EncoderConfig {
        match self {
            Self::Cpu(e) => &e.config,
            Self::Gpu(e) => &e.config,
        }
    }

    /// A feature service over the shared encoder.
    pub fn service(&self) -> Box<dyn FeatureService + Send> {
        match self {
            Self::Cpu(e) => Box::new(EncoderFeatures::new(e.clone())),
            Self::Gpu(e) => Box::new(EncoderFeatures::new(e.clone())),
        }
    }

    /// As [`Encoder::encode_rgb`].
    pub fn encode_rgb(
        &self,
        images: &[&[u8]],
        height: usize,
        width: usize,
    ) -> Result<ImageOutput, ModelError> {
        match self {
            Self::Cpu(e) => e.encode_rgb(images, height, width),
            Self::Gpu(e) => e.encode_rgb(images, height, width),
        }
    }

    /// As [`Encoder::encode_text`].
    pub fn encode_text(&self, texts: &[&str]) -> Result<Vec<f32>, ModelError> {
        match self {
            Self::Cpu(e) => e.encode_text(texts),
            Self::Gpu(e) => e.encode_text(texts),
        }
    }
}

pub struct EncoderFeatures<B: Backend> {
    encoder: Arc<Encoder<B>>,
}

impl<B: Backend> EncoderFeatures<B> {
    pub fn new(encoder: Arc<Encoder<B>>) -> Self {
        Self { encoder }
    }
}

/// The stride of the feature map of a `height x width` view over a `grid x grid` patch grid:
/// cells about as large as the patches along the shorter side.
fn stride(height: usize, width: usize, grid: usize) -> usize {
    (height.min(width) / grid).max(1)
}

/// The patch features `[grid * grid, d]` of a view resized whole to the tower's square input,
/// as a map of cells of `stride` pixels, each cell the patch under its centre.
fn resample(patches: &[f32], grid: usize, d: usize, height: usize, width: usize) -> FeatureMap {
    let s = stride(height, width, grid);
    let (rows, cols) = (height.div_ceil(s), width.div_ceil(s));
    let mut data = Vec::with_capacity(rows * cols * d);
    let patch = |centre: usize, extent: usize| (centre * grid / extent).min(grid - 1);
    for r in 0..rows {
        let py = patch((r * s + s / 2).min(height - 1), height);
        for c in 0..cols {
            let px = patch((c * s + s / 2).min(width - 1), width);
            let at = (py * grid + px) * d;
            data.extend_from_slice(&patches[at..at + d]);
        }
    }
    FeatureMap {
        stride: s,
        d_f: d,
        data,
    }
}

impl<B: Backend> FeatureService for EncoderFeatures<B> {
    fn d_f(&self) -> usize {
        self.encoder.config.embed_dim
    }

    fn frame_features(&mut self, frame: &CameraFrame) -> Result<FeatureMap, FeatureError> {
        Ok(self.frames_features(std::slice::from_ref(frame))?.remove(0))
    }

    fn frames_features(&mut self, frames: &[CameraFrame]) -> Result<Vec<FeatureMap>, FeatureError> {
        let Some(first) = frames.first() else {
            return Ok(vec![]);
        };
        let (h, w) = (first.intrinsics.height, first.intrinsics.width);
        if let Some(f) = frames
            .iter()
            .find(|f| (f.intrinsics.height, f.intrinsics.width) != (h, w))
        {
            return Err(FeatureError::View {
                view: f.name.clone(),
                reason: format!(
                    "{} x {} pixels, the first view {h} x {w}: the encoder takes one size a step",
                    f.intrinsics.height, f.intrinsics.width
                ),
            });
        }
        if let Some(f) = frames.iter().find(|f| f.rgb.len() != h * w * 3) {
            return Err(FeatureError::View {
                view: f.name.clone(),
                reason: format!(
                    "rgb has {} bytes, expected {h} x {w} x 3 (the encoder needs the colour image)",
                    f.rgb.len()
                ),
            });
        }
        let images: Vec<&[u8]> = frames.iter().map(|f| f.rgb.as_slice()).collect();
        let out = self
            .encoder
            .encode_rgb(&images, h, w)
            .map_err(|e| FeatureError::Input(e.to_string()))?;
        let (grid, d) = (self.encoder.config.vision.grid(), self.d_f());
        Ok(out
            .patches
            .chunks_exact(grid * grid * d)
            .map(|p| resample(p, grid, d, h, w))
            .collect())
    }

    fn text_feature(&mut self, text: &str) -> Result<Vec<f32>, FeatureError> {
        self.encoder
            .encode_text(&[text])
            .map_err(|e| FeatureError::Input(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_cell_takes_the_patch_under_its_centre() {
        // A 2 x 2 grid of patches (feature = patch index) over a 6 x 8 view: stride 3, cells
        // 2 x 3; the cell centres at x = 1, 4, 7 fall in patches 0, 1, 1.
        let patches = [0.0, 1.0, 2.0, 3.0];
        let m = resample(&patches, 2, 1, 6, 8);
        assert_eq!(m.stride, 3);
        assert_eq!(m.data, vec![0.0, 1.0, 1.0, 2.0, 3.0, 3.0]);
    }
}
