//! RMSNorm as a layer: one parameterised struct for both families' forms.

use crate::backend::{Backend, Cpu};

use crate::model::{ModelError, Weights};

pub struct RmsNorm<B: Backend = Cpu> {
    pub(crate) weight: B::Tensor,
    pub(crate) eps: f32,
    /// 0 for `w * x_hat` (Qwen3), 1 for `(1 + w) * x_hat` (Qwen3.5).
    pub(crate) offset: f32,
}

impl RmsNorm {
    pub fn new(w: &Weights, dim: usize, eps: f64, offset: f32) -> Result<Self, ModelError> {
        Ok(Self {
            weight: w.get_f32("weight", &[dim])?,
            eps: eps as f32,
            offset,
        })
    }

    pub(crate) fn on<B: Backend>(&self, b: &B) -> RmsNorm<B> {
        RmsNorm {
            weight: b.upload(&self.weight),
            eps: self.eps,
            offset: self.offset,
        }
    }
}

impl<B: Backend> RmsNorm<B> {
    /// Normalises each row of `weight.len()` features of `x` in place.
    pub fn forward(&self, b: &B, x: &mut B::Tensor) {
        b.rms_norm(x, &self.weight, self.eps, self.offset);
    }
}
