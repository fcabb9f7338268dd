//! GLaM's context as backbone inputs, assembled on the backend that runs it: the host gives the
//! goal and pose embeddings and each history step's token inputs `[n, width]`; `map_in` and the
//! step's embedding make the map tokens there, so only `width` values a token go to the device.

use crate::backend::{Backend, Cpu};
use crate::model::linear::Linear;
use crate::model::{Backbone, ContextCache, GlamConfig, ModelError, Weights};

pub(crate) struct MapInput<B: Backend = Cpu> {
    map_in: Linear<B>,
    /// What `map_in` takes per token: `D_f`, and the cell's one-hot channels in version 2.
    width: usize,
    /// Per history step h, `hist_embed[h]` repeated for the N tokens a step may hold,
    /// `[N, hidden]`: one add gives every token of the step its embedding.
    steps: Vec<B::Tensor>,
}

/// A context's inputs as the host makes them, kept to make the context again elsewhere.
#[derive(Clone, Debug)]
pub(crate) struct ContextInputs {
    /// The goal tokens' and the pose token's embeddings, `[G + 1, hidden]`.
    pub head: Vec<f32>,
    /// Per history step: its index and its tokens' inputs `[n, width]` (the feature, and in
    /// version 2 the cell's one-hot level and kind), nearest first.
    pub steps: Vec<(usize, Vec<f32>)>,
    /// The positions of every context token, three rows.
    pub pos: [Vec<i64>; 3],
}

impl MapInput {
    pub fn new(c: &GlamConfig, hidden: usize, w: &Weights) -> Result<Self, ModelError> {
        let hist = w.get_f32("hist_embed", &[c.h, hidden])?;
        let width = c.d_f + c.cell_channels();
        Ok(Self {
            map_in: Linear::new(&w.pp("map_in"), hidden, width, true)?,
            width,
            steps: hist
                .chunks_exact(hidden)
                .map(|row| row.repeat(c.n))
                .collect(),
        })
    }

    pub fn on<B: Backend>(&self, b: &B) -> MapInput<B> {
        MapInput {
            map_in: self.map_in.on(b),
            width: self.width,
            steps: self.steps.iter().map(|s| b.upload(s)).collect(),
        }
    }
}

impl<B: Backend> MapInput<B> {
    /// The context of `x` run through `backbone` (on this input's backend).
    pub fn prefill(
        &self,
        backbone: &Backbone<B>,
        x: &ContextInputs,
    ) -> Result<ContextCache<B>, ModelError> {
        let b = backbone.backend();
        let hidden = backbone.config.hidden_size;
        let mut embeds = b.zeros(x.pos[0].len() * hidden);
        b.copy_into(&b.input(&x.head), 0, &mut embeds, 0, x.head.len());
        let mut at = x.head.len();
        for (h, feats) in &x.steps {
            let n = feats.len() / self.width;
            if n == 0 {
                continue;
            }
            let mut tokens = self.map_in.forward(b, &b.input(feats), n);
            b.add(&mut tokens, &self.steps[*h]);
            b.copy_into(&tokens, 0, &mut embeds, at, n * hidden);
            at += n * hidden;
        }
        let pos = [&x.pos[0][..], &x.pos[1][..], &x.pos[2][..]];
        backbone.prefill_embeds(embeds, pos)
    }
}
