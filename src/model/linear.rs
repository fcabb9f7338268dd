//! `y = x Wᵀ + b` over a weight as its backend keeps it (a checkpoint weight of any dtype on
//! the CPU).

use crate::backend::{Backend, Cpu};

use super::{ModelError, Weights};

pub struct Linear<B: Backend = Cpu> {
    pub weight: B::Weight,
    pub(crate) bias: Option<B::Tensor>,
}

impl Linear {
    /// Loads `{prefix}.weight` of shape `[out, in]`, and `{prefix}.bias` when `bias`.
    pub fn new(w: &Weights, out_dim: usize, in_dim: usize, bias: bool) -> Result<Self, ModelError> {
        Ok(Self {
            weight: w.get("weight", &[out_dim, in_dim])?,
            bias: if bias {
                Some(w.get_f32("bias", &[out_dim])?)
            } else {
                None
            },
        })
    }

    /// The same layer on backend `b`.
    pub(crate) fn on<B: Backend>(&self, b: &B) -> Linear<B> {
        Linear {
            weight: b.weight(&self.weight),
            bias: self.bias.as_ref().map(|v| b.upload(v)),
        }
    }
}

impl<B: Backend> Linear<B> {
    /// `x: [rows, in] -> [rows, out]`.
    pub fn forward(&self, b: &B, x: &B::Tensor, rows: usize) -> B::Tensor {
        b.linear(x, rows, &self.weight, self.bias.as_ref())
    }
}
