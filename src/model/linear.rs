//! `y = x Wᵀ + b` over a checkpoint weight of any dtype.

use crate::backend::cpu::matmul::linear;
use crate::tensor::Weight;

use super::{ModelError, Weights};

pub struct Linear {
    pub weight: Weight,
    pub(crate) bias: Option<Vec<f32>>,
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

    pub fn out_dim(&self) -> usize {
        self.weight.shape[0]
    }

    /// `x: [rows, in] -> [rows, out]`.
    pub fn forward(&self, x: &[f32], rows: usize) -> Vec<f32> {
        let mut y = vec![0.0f32; rows * self.out_dim()];
        linear(x, rows, &self.weight, self.bias.as_deref(), &mut y);
        y
    }
}
