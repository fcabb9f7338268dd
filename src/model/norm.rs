//! RMSNorm as a layer: one parameterised struct for both families' forms.

use crate::backend::cpu::norm::rms_norm;

use super::{ModelError, Weights};

pub struct RmsNorm {
    pub(crate) weight: Vec<f32>,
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

    /// Normalises each row of `weight.len()` features of `x` in place.
    pub fn forward(&self, x: &mut [f32]) {
        rms_norm(x, &self.weight, self.eps, self.offset);
    }
}
