//! The vision tower: patches as one GEMM, learned positions, the encoder stack, and the two
//! outputs the memory needs: the image's embedding and every patch's feature in the same space
//! (the dense recipe of `docs/encoder.md`).

use crate::backend::{Backend, Cpu};
use crate::model::linear::Linear;
use crate::model::{ModelError, Weights};

use super::config::{EncoderConfig, EncoderFamily, VisionConfig};
use super::layers::{LayerNorm, Mlp, SelfAttention, Tower};

/// How the tokens become the image-text space.
enum Head<B: Backend> {
    /// SigLIP: a learned probe attends over the patches, then a residual MLP.
    Pooling {
        probe: B::Tensor,
        attention: SelfAttention<B>,
        layernorm: LayerNorm<B>,
        mlp: Mlp<B>,
    },
    /// CLIP: the class token, post-normed, projected.
    Projection(Linear<B>),
}

pub struct VisionTower<B: Backend = Cpu> {
    config: VisionConfig,
    family: EncoderFamily,
    /// The patch convolution's `[h, c p p]` weight: stride = kernel, so a GEMM over patches.
    patch_embedding: Linear<B>,
    class_embedding: Option<B::Tensor>,
    /// `[tokens, h]`, the class token's row first where there is one.
    position_embedding: Vec<f32>,
    pre_layrnorm: Option<LayerNorm<B>>,
    encoder: Tower<B>,
    post_layernorm: LayerNorm<B>,
    head: Head<B>,
}

/// One batch of images through the tower.
pub struct ImageOutput {
    /// `[batch, embed_dim]`: `get_image_features` of `transformers`.
    pub embeds: Vec<f32>,
    /// `[batch, grid * grid, embed_dim]`, row-major over the patch grid.
    pub patches: Vec<f32>,
    /// With `states`: each layer's input and the last output, `[batch, tokens, h]` each.
    pub hidden_states: Vec<Vec<f32>>,
}

impl VisionTower {
    /// `vision_model.*` (and CLIP's `visual_projection`) under `root`.
    pub fn new(cfg: &EncoderConfig, root: &Weights) -> Result<Self, ModelError> {
        let v = &cfg.vision;
        let (h, eps) = (v.tower.hidden_size, v.tower.layer_norm_eps);
        let w = root.pp("vision_model");
        let emb = w.pp("embeddings");
        let (c, p) = (v.num_channels, v.patch_size);
        let mut weight = emb.pp("patch_embedding").get("weight", &[h, c, p, p])?;
        weight.shape = vec![h, c * p * p];
        let clip = cfg.family == EncoderFamily::Clip;
        let patch_embedding = Linear {
            weight,
            bias: if clip {
                None
            } else {
                Some(emb.pp("patch_embedding").get_f32("bias", &[h])?)
            },
        };
        let tokens = v.grid() * v.grid() + usize::from(clip);
        let head = match cfg.family {
            EncoderFamily::Siglip => {
                let hw = w.pp("head");
                Head::Pooling {
                    probe: hw.get_f32("probe", &[1, 1, h])?,
                    attention: SelfAttention::packed(&v.tower, &hw.pp("attention"))?,
                    layernorm: LayerNorm::new(&hw.pp("layernorm"), h, eps)?,
                    mlp: Mlp::new(&v.tower, &hw.pp("mlp"))?,
                }
            }
            EncoderFamily::Clip => Head::Projection(Linear::new(
                &root.pp("visual_projection"),
                cfg.embed_dim,
                h,
                false,
            )?),
        };
        Ok(Self {
            config: v.clone(),
            family: cfg.family,
            patch_embedding,
            class_embedding: if clip {
                Some(emb.get_f32("class_embedding", &[h])?)
            } else {
                None
            },
            position_embedding: emb
                .pp("position_embedding")
                .get_f32("weight", &[tokens, h])?,
            pre_layrnorm: if clip {
                Some(LayerNorm::new(&w.pp("pre_layrnorm"), h, eps)?)
            } else {
                None
            },
            encoder: Tower::new(&v.tower, &w.pp("encoder"), false)?,
            post_layernorm: LayerNorm::new(&w.pp("post_layernorm"), h, eps)?,
            head,
        })
    }

    pub(crate) fn on<B: Backend>(&self, b: &B) -> VisionTower<B> {
        VisionTower {
            config: self.config.clone(),
            family: self.family,
            patch_embedding: self.patch_embedding.on(b),
            class_embedding: self.class_embedding.as_ref().map(|t| b.upload(t)),
            position_embedding: self.position_embedding.clone(),
            pre_layrnorm: self.pre_layrnorm.as_ref().map(|n| n.on(b)),
            encoder: self.encoder.on(b),
            post_layernorm: self.post_layernorm.on(b),
            head: match &self.head {
                Head::Pooling {
                    probe,
                    attention,
                    layernorm,
                    mlp,
                } => Head::Pooling {
                    probe: b.upload(probe),
                    attention: attention.on(b),
                    layernorm: layernorm.on(b),
                    mlp: mlp.on(b),
                },
                Head::Projection(p) => Head::Projection(p.on(b)),
            },
        }
    }
}

/// `pixels [batch, c, s, s]` as rows of patches `[batch * grid^2, c p p]`, each patch's values
/// in the convolution weight's (channel, row, column) order.
fn patches(pixels: &[f32], v: &VisionConfig, batch: usize) -> Vec<f32> {
    let (c, s, p, g) = (v.num_channels, v.image_size, v.patch_size, v.grid());
    let mut out = Vec::with_capacity(pixels.len());
    for img in pixels.chunks_exact(c * s * s).take(batch) {
        for gy in 0..g {
            for gx in 0..g {
                for ch in 0..c {
                    for y in 0..p {
                        let row = (ch * s + gy * p + y) * s + gx * p;
                        out.extend_from_slice(&img[row..row + p]);
                    }
                }
            }
        }
    }
    out
}

impl<B: Backend> VisionTower<B> {
    /// The embeddings and patch features of `batch` images `[batch, c, s, s]`, normalised as
    /// the checkpoint's processor does.
    pub fn forward(
        &self,
        b: &B,
        pixels: &[f32],
        batch: usize,
        states: bool,
    ) -> Result<ImageOutput, ModelError> {
        let v = &self.config;
        let (c, s, h) = (v.num_channels, v.image_size, v.tower.hidden_size);
        if batch == 0 || pixels.len() != batch * c * s * s {
            return Err(ModelError::input(
                "pixel_values",
                format!(
                    "{} values, expected {batch} images x {c} x {s} x {s}",
                    pixels.len()
                ),
            ));
        }
        let n = v.grid() * v.grid();
        let tokens = self.position_embedding.len() / h;
        let patch_rows =
            self.patch_embedding
                .forward(b, &b.input(&patches(pixels, v, batch)), batch * n);
        let mut x = match &self.class_embedding {
            None => patch_rows,
            Some(class) => {
                let mut x = b.zeros(batch * tokens * h);
                for i in 0..batch {
                    b.copy_into(class, 0, &mut x, i * tokens * h, h);
                    b.copy_into(&patch_rows, i * n * h, &mut x, (i * tokens + 1) * h, n * h);
                }
                x
            }
        };
        b.add(&mut x, &b.input(&self.position_embedding.repeat(batch)));
        if let Some(norm) = &self.pre_layrnorm {
            norm.forward(b, &mut x);
        }
        let mut hidden_states = Vec::new();
        let clip = self.family == EncoderFamily::Clip;
        let last_input = self.encoder.forward(
            b,
            &mut x,
            batch,
            tokens,
            clip,
            states.then_some(&mut hidden_states),
        )?;
        let (embeds, dense) = match &self.head {
            Head::Pooling {
                probe,
                attention,
                layernorm,
                mlp,
            } => {
                self.post_layernorm.forward(b, &mut x);
                let mut probes = b.zeros(batch * h);
                for i in 0..batch {
                    b.copy_into(probe, 0, &mut probes, i * h, h);
                }
                let pool = |mut y: B::Tensor, rows: usize| {
                    let m = mlp.forward(b, &layernorm.normed(b, &y), rows);
                    b.add(&mut y, &m);
                    y
                };
                let valid = b.flags(&vec![true; batch * n]);
                let pooled = attention.forward(b, &probes, &x, &valid, batch, 1, n, false)?;
                let dense = attention.values(b, &x, batch * n);
                (pool(pooled, batch), pool(dense, batch * n))
            }
            Head::Projection(proj) => {
                let mut class = b.zeros(batch * h);
                for i in 0..batch {
                    b.copy_into(&x, i * tokens * h, &mut class, i * h, h);
                }
                self.post_layernorm.forward(b, &mut class);
                let embeds = proj.forward(b, &class, batch);
                // The last layer's value path from its normed input, patch tokens only.
                let last = self.encoder.layers.last().expect("a tower has layers");
                let last_input = last_input.expect("kept for CLIP");
                let normed = last.attention_input(b, &last_input);
                let mut values = last.self_attn.values(b, &normed, batch * tokens);
                self.post_layernorm.forward(b, &mut values);
                let all = proj.forward(b, &values, batch * tokens);
                let d = b.len(&all) / (batch * tokens);
                let mut dense = b.zeros(batch * n * d);
                for i in 0..batch {
                    b.copy_into(&all, (i * tokens + 1) * d, &mut dense, i * n * d, n * d);
                }
                (embeds, dense)
            }
        };
        Ok(ImageOutput {
            embeds: b.download(&embeds)?,
            patches: b.download(&dense)?,
            hidden_states,
        })
    }
}
