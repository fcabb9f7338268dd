//! The SwiGLU MLP: `down(silu(gate(x)) * up(x))`.

use crate::backend::{Backend, Cpu};

use crate::model::linear::Linear;
use crate::model::{BackboneConfig, ModelError, Weights};

pub struct Mlp<B: Backend = Cpu> {
    pub(crate) gate_proj: Linear<B>,
    pub(crate) up_proj: Linear<B>,
    pub(crate) down_proj: Linear<B>,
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

    pub(crate) fn on<B: Backend>(&self, b: &B) -> Mlp<B> {
        Mlp {
            gate_proj: self.gate_proj.on(b),
            up_proj: self.up_proj.on(b),
            down_proj: self.down_proj.on(b),
        }
    }
}

impl<B: Backend> Mlp<B> {
    /// `x: [rows, hidden] -> [rows, hidden]`.
    pub fn forward(&self, b: &B, x: &B::Tensor, rows: usize) -> B::Tensor {
        let mut gate = self.gate_proj.forward(b, x, rows);
        b.swiglu(&mut gate, &self.up_proj.forward(b, x, rows));
        self.down_proj.forward(b, &gate, rows)
    }
}
