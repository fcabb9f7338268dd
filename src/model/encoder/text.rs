//! The text tower: token and position embeddings, the encoder stack (causal for CLIP), the final
//! norm, one pooled token per text, and its map into the image-text space.

use crate::backend::cpu::embedding::embedding;
use crate::backend::{Backend, Cpu};
use crate::model::linear::Linear;
use crate::model::{ModelError, Weights};
use crate::tensor::Weight;

use super::config::{EncoderConfig, EncoderFamily, TextConfig};
use super::layers::{LayerNorm, Tower};

pub struct TextTower<B: Backend = Cpu> {
    config: TextConfig,
    family: EncoderFamily,
    token_embedding: Weight,
    position_embedding: Weight,
    encoder: Tower<B>,
    final_layer_norm: LayerNorm<B>,
    /// SigLIP's `text_model.head` (biased) or CLIP's `text_projection`.
    head: Linear<B>,
}

/// One batch of texts through the tower.
pub struct TextOutput {
    /// `[batch, embed_dim]`: `get_text_features` of `transformers`.
    pub embeds: Vec<f32>,
    /// With `states`: each layer's input and the last output, `[batch, seq, h]` each.
    pub hidden_states: Vec<Vec<f32>>,
}

impl TextTower {
    pub fn new(cfg: &EncoderConfig, root: &Weights) -> Result<Self, ModelError> {
        let t = &cfg.text;
        let h = t.tower.hidden_size;
        let w = root.pp("text_model");
        let emb = w.pp("embeddings");
        let head = match cfg.family {
            EncoderFamily::Siglip => Linear::new(&w.pp("head"), cfg.embed_dim, h, true)?,
            EncoderFamily::Clip => {
                Linear::new(&root.pp("text_projection"), cfg.embed_dim, h, false)?
            }
        };
        Ok(Self {
            config: t.clone(),
            family: cfg.family,
            token_embedding: emb
                .pp("token_embedding")
                .get("weight", &[t.vocab_size, h])?,
            position_embedding: emb
                .pp("position_embedding")
                .get("weight", &[t.max_position_embeddings, h])?,
            encoder: Tower::new(
                &t.tower,
                &w.pp("encoder"),
                cfg.family == EncoderFamily::Clip,
            )?,
            final_layer_norm: LayerNorm::new(&w.pp("final_layer_norm"), h, t.tower.layer_norm_eps)?,
            head,
        })
    }

    pub(crate) fn on<B: Backend>(&self, b: &B) -> TextTower<B> {
        TextTower {
            config: self.config.clone(),
            family: self.family,
            token_embedding: self.token_embedding.clone(),
            position_embedding: self.position_embedding.clone(),
            encoder: self.encoder.on(b),
            final_layer_norm: self.final_layer_norm.on(b),
            head: self.head.on(b),
        }
    }
}

impl<B: Backend> TextTower<B> {
    /// The token each text is pooled at: SigLIP's last (its texts are padded to a fixed length),
    /// CLIP's first end-of-text token (or, in files from before `transformers` fixed its
    /// `eos_token_id`, which say 2, the largest id).
    fn pooled_at(&self, ids: &[i64]) -> Result<usize, ModelError> {
        match self.family {
            EncoderFamily::Siglip => Ok(ids.len() - 1),
            EncoderFamily::Clip if self.config.eos_token_id == 2 => Ok(ids
                .iter()
                .enumerate()
                .fold(0, |best, (i, &id)| if id > ids[best] { i } else { best })),
            EncoderFamily::Clip => ids
                .iter()
                .position(|&id| id == self.config.eos_token_id as i64)
                .ok_or_else(|| {
                    ModelError::input(
                        "input_ids",
                        format!(
                            "a text without the end-of-text token {} (CLIP pools at it)",
                            self.config.eos_token_id
                        ),
                    )
                }),
        }
    }

    /// The embeddings of `batch` texts of `seq` token ids each (`ids [batch * seq]`).
    pub fn forward(
        &self,
        b: &B,
        ids: &[i64],
        batch: usize,
        states: bool,
    ) -> Result<TextOutput, ModelError> {
        let t = &self.config;
        let h = t.tower.hidden_size;
        if batch == 0 || ids.is_empty() || !ids.len().is_multiple_of(batch) {
            return Err(ModelError::input(
                "input_ids",
                format!("{} ids for {batch} texts of one length", ids.len()),
            ));
        }
        let seq = ids.len() / batch;
        if seq > t.max_position_embeddings {
            return Err(ModelError::input(
                "input_ids",
                format!(
                    "{seq} tokens per text, more than max_position_embeddings = {}",
                    t.max_position_embeddings
                ),
            ));
        }
        let rows: Vec<usize> = ids
            .iter()
            .map(|&id| {
                usize::try_from(id)
                    .ok()
                    .filter(|&i| i < t.vocab_size)
                    .ok_or_else(|| {
                        ModelError::input(
                            "input_ids",
                            format!("id {id} outside the vocabulary of {}", t.vocab_size),
                        )
                    })
            })
            .collect::<Result<_, _>>()?;
        let mut e = vec![0.0f32; rows.len() * h];
        embedding(&self.token_embedding, &rows, &mut e);
        let mut pos = vec![0.0f32; seq * h];
        embedding(
            &self.position_embedding,
            &(0..seq).collect::<Vec<_>>(),
            &mut pos,
        );
        for (row, p) in e
            .chunks_exact_mut(seq * h)
            .flat_map(|text| text.chunks_exact_mut(h).zip(pos.chunks_exact(h)))
        {
            row.iter_mut().zip(p).for_each(|(x, y)| *x += y);
        }
        let mut x = b.input(&e);
        let mut hidden_states = Vec::new();
        self.encoder.forward(
            b,
            &mut x,
            batch,
            seq,
            false,
            states.then_some(&mut hidden_states),
        )?;
        self.final_layer_norm.forward(b, &mut x);
        let mut pooled = b.zeros(batch * h);
        for (i, text) in ids.chunks_exact(seq).enumerate() {
            let at = self.pooled_at(text)?;
            b.copy_into(&x, (i * seq + at) * h, &mut pooled, i * h, h);
        }
        Ok(TextOutput {
            embeds: b.download(&self.head.forward(b, &pooled, batch))?,
            hidden_states,
        })
    }
}
