//! A frozen vision-language encoder from a Hugging Face checkpoint as published (SigLIP, the
//! fixed-resolution SigLIP 2 checkpoints, CLIP): the image and text towers over the backend op
//! interface, written once, moved to a GPU with [`Encoder::on`]. `docs/encoder.md` gives the
//! recipe of the dense (per-patch) features and what the preprocessing keeps of the processors'.

mod config;
mod layers;
mod pixels;
mod service;
mod text;
mod vision;

use std::path::Path;
use std::sync::Arc;

pub use config::{EncoderConfig, EncoderFamily, TextConfig, TowerConfig, VisionConfig};
pub use pixels::Normalisation;
pub use service::{EncoderFeatures, FeatureSource, SharedEncoder};
pub use text::TextOutput;
pub use vision::ImageOutput;

use crate::backend::{Backend, Cpu};
use crate::model::{GoalTokenizer, ModelError, Weights};
use crate::tensor::{Checkpoint, WeightDtype};

use text::TextTower;
use vision::VisionTower;

pub struct Encoder<B: Backend = Cpu> {
    pub config: EncoderConfig,
    backend: Arc<B>,
    vision: VisionTower<B>,
    text: TextTower<B>,
    tokenizer: Option<Arc<GoalTokenizer>>,
    /// What texts are padded with: the tokenizer's pad token, as the processors pad, else the
    /// config's `pad_token_id`.
    pad_id: i64,
    normalisation: Normalisation,
}

/// The tokenizer's pad token: `tokenizer_config.json`'s `pad_token` (a string or an added-token
/// object), else the padding of `tokenizer.json`. SigLIP 2's configs name no `pad_token_id`, and
/// `transformers`' default (1) is their end-of-text token, while the processor pads with
/// `<pad>` (0).
fn pad_token(dir: &Path, tok: &GoalTokenizer) -> Result<Option<i64>, ModelError> {
    let path = dir.join("tokenizer_config.json");
    if path.exists() {
        let json = crate::model::fields::read_json(&path)?;
        let token = match json.get("pad_token") {
            Some(serde_json::Value::String(s)) => Some(s.as_str()),
            Some(v) => v.get("content").and_then(|c| c.as_str()),
            None => None,
        };
        if let Some(token) = token {
            return tok
                .token_id(token)
                .map(Some)
                .ok_or_else(|| ModelError::Config {
                    path,
                    field: "pad_token".into(),
                    reason: format!("{token:?} is not in tokenizer.json's vocabulary"),
                });
        }
    }
    Ok(tok.pad_id())
}

impl Encoder {
    /// `config.json`, `model.safetensors` (or shards) and, where present, `tokenizer.json` and
    /// `preprocessor_config.json` of a model directory.
    pub fn load(dir: &Path) -> Result<Self, ModelError> {
        let config = EncoderConfig::from_file(&dir.join("config.json"))?;
        let ckpt = Checkpoint::open(dir)?;
        ckpt.check_finite()?;
        let mut enc = Self::new(config, &Weights::new(&ckpt))?;
        let tok = dir.join("tokenizer.json");
        if tok.exists() {
            let tokenizer = GoalTokenizer::from_file(&tok)?;
            if let Some(id) = pad_token(dir, &tokenizer)? {
                enc.pad_id = id;
            }
            enc.tokenizer = Some(Arc::new(tokenizer));
        }
        enc.normalisation =
            Normalisation::from_dir(dir, enc.config.family, enc.config.vision.num_channels)?;
        Ok(enc)
    }

    /// Random weights at `config`'s sizes (benchmarks).
    pub fn random(
        config: EncoderConfig,
        seed: u64,
        dtype: WeightDtype,
    ) -> Result<Self, ModelError> {
        Self::new(config, &Weights::random(seed, dtype))
    }

    fn new(config: EncoderConfig, w: &Weights) -> Result<Self, ModelError> {
        let normalisation = Normalisation::of(config.family, config.vision.num_channels);
        Ok(Self {
            pad_id: config.text.pad_token_id as i64,
            vision: VisionTower::new(&config, w)?,
            text: TextTower::new(&config, w)?,
            config,
            backend: Arc::new(Cpu::default()),
            tokenizer: None,
            normalisation,
        })
    }

    /// The same encoder on `backend` (weights uploaded once).
    pub fn on<B: Backend>(&self, backend: Arc<B>) -> Encoder<B> {
        Encoder {
            config: self.config.clone(),
            vision: self.vision.on(&*backend),
            text: self.text.on(&*backend),
            backend,
            tokenizer: self.tokenizer.clone(),
            pad_id: self.pad_id,
            normalisation: self.normalisation.clone(),
        }
    }
}

impl<B: Backend> Encoder<B> {
    pub fn backend(&self) -> &B {
        &self.backend
    }

    /// `pixel_values [batch, c, s, s]`, normalised as the checkpoint's processor does.
    pub fn encode_pixels(
        &self,
        pixels: &[f32],
        batch: usize,
        states: bool,
    ) -> Result<ImageOutput, ModelError> {
        self.vision.forward(&self.backend, pixels, batch, states)
    }

    /// RGB images, `height x width x 3` bytes each, resized to the tower's input and normalised
    /// (`docs/encoder.md`).
    pub fn encode_rgb(
        &self,
        images: &[&[u8]],
        height: usize,
        width: usize,
    ) -> Result<ImageOutput, ModelError> {
        let s = self.config.vision.image_size;
        let mut pixels = Vec::with_capacity(images.len() * 3 * s * s);
        for (i, img) in images.iter().enumerate() {
            pixels.extend(
                self.normalisation
                    .pixels(img, height, width, s)
                    .map_err(|r| ModelError::input(&format!("images[{i}]"), r))?,
            );
        }
        self.encode_pixels(&pixels, images.len(), false)
    }

    /// `batch` texts of one length as token ids.
    pub fn encode_ids(
        &self,
        ids: &[i64],
        batch: usize,
        states: bool,
    ) -> Result<TextOutput, ModelError> {
        self.text.forward(&self.backend, ids, batch, states)
    }

    /// Texts through `tokenizer.json` as the processors call it: SigLIP's padded to
    /// `max_position_embeddings` with the tokenizer's pad token, CLIP's to the longest of the batch (its
    /// causal tower never looks past the end-of-text token it pools at).
    pub fn encode_text(&self, texts: &[&str]) -> Result<Vec<f32>, ModelError> {
        let tok = self.tokenizer.as_ref().ok_or_else(|| {
            ModelError::input("text", "the model directory has no tokenizer.json")
        })?;
        let t = &self.config.text;
        let mut seqs: Vec<Vec<i64>> = texts
            .iter()
            .map(|s| tok.encode_special(s))
            .collect::<Result<_, _>>()?;
        let len = match self.config.family {
            EncoderFamily::Siglip => t.max_position_embeddings,
            EncoderFamily::Clip => seqs.iter().map(Vec::len).max().unwrap_or(0),
        };
        if let Some((i, s)) = seqs
            .iter()
            .enumerate()
            .find(|(_, s)| s.len() > t.max_position_embeddings)
        {
            return Err(ModelError::input(
                &format!("text[{i}]"),
                format!(
                    "{} tokens, more than max_position_embeddings = {}",
                    s.len(),
                    t.max_position_embeddings
                ),
            ));
        }
        for s in &mut seqs {
            s.resize(len, self.pad_id);
        }
        Ok(self.encode_ids(&seqs.concat(), texts.len(), false)?.embeds)
    }
}
