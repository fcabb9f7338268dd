//! The SwiGLU MLP: `down(silu(gate(x)) * up(x))`.

use crate::backend::cpu::activation::swiglu;

use super::linear::Linear;
use super::{BackboneConfig, ModelError, Weights};

pub struct Mlp {
    pub(crate) gate_proj: Linear,
    pub(crate) up_proj: Linear,
    pub(crate) down_proj: Linear,
}

impl Mlp {
    pub fn new(cfg: &BackboneConfig, w: &Weights) -> Result<Self, ModelError> {
        let (h, i) = (cfg.hidden_size, cfg.intermediate_size);
        Ok(Self {
            gate_proj: Linear::new(&w.pp("gate_proj"), i, h, false)?,
            up_proj: Linear::new(&w.pp("up_proj"), i, h, false)?,
            down_proj: Linear::new(&w.pp("down_proj"), h, i, false)?,
        })
    }

    /// `x: [rows, hidden] -> [rows, hidden]`.
    pub fn forward(&self, x: &[f32], rows: usize) -> Vec<f32> {
        let mut gate = self.gate_proj.forward(x, rows);
        let up = self.up_proj.forward(x, rows);
        swiglu(&mut gate, &up);
        self.down_proj.forward(&gate, rows)
    }
}
