//! GLaM's heads and waypoint coder on the GPU: after a query read on the device, the map and
//! waypoint heads, the decoder `rho` (and, for scoring, the encoder `phi` with its LayerNorm)
//! run there too; only their small outputs come back.

use crate::backend::gpu::{self, Gpu, GpuBuffer};

use super::gpu_backbone::GpuLinear;
use super::linear::Linear;
use super::waypoint::{WaypointCoder, LAYER_NORM_EPS};
use super::ModelError;

pub(crate) struct GpuHeads {
    map_head: GpuLinear,
    waypoint_head: GpuLinear,
    enc_in: GpuLinear,
    enc_out: GpuLinear,
    enc_norm_weight: GpuBuffer,
    enc_norm_bias: GpuBuffer,
    dec_in: GpuLinear,
    dec_out: GpuLinear,
}

/// Outputs of the heads for one read: `[F*Q, D_f]`, `[F, D_w]` and the decoder's `u [F, 4]`.
pub(crate) struct HeadOutputs {
    pub future_map: Vec<f32>,
    pub waypoint_latents: Vec<f32>,
    pub u: Vec<f32>,
}

impl GpuHeads {
    pub fn new(
        gpu: &Gpu,
        map_head: &Linear,
        waypoint_head: &Linear,
        coder: &WaypointCoder,
    ) -> Self {
        Self {
            map_head: GpuLinear::new(gpu, map_head),
            waypoint_head: GpuLinear::new(gpu, waypoint_head),
            enc_in: GpuLinear::new(gpu, &coder.enc_in),
            enc_out: GpuLinear::new(gpu, &coder.enc_out),
            enc_norm_weight: gpu.upload(&coder.enc_norm_weight),
            enc_norm_bias: gpu.upload(&coder.enc_norm_bias),
            dec_in: GpuLinear::new(gpu, &coder.dec_in),
            dec_out: GpuLinear::new(gpu, &coder.dec_out),
        }
    }

    /// The heads over read hidden states `[visual + f, hidden]`: the first `visual` rows are
    /// visual queries, the last `f` waypoint queries.
    pub fn forward(
        &self,
        gpu: &Gpu,
        hidden: &GpuBuffer,
        visual: usize,
        f: usize,
    ) -> Result<HeadOutputs, ModelError> {
        let width = hidden.len / (visual + f);
        let (vis, way) = (gpu.output(visual * width), gpu.output(f * width));
        gpu.copy_into(hidden, 0, &vis, 0, visual * width);
        gpu.copy_into(hidden, visual * width, &way, 0, f * width);
        let future_map = self.map_head.forward(gpu, &vis, visual);
        let latents = self.waypoint_head.forward(gpu, &way, f);
        let h = self.dec_in.forward(gpu, &latents, f);
        gpu::activation::silu(gpu, &h);
        let u = self.dec_out.forward(gpu, &h, f);
        Ok(HeadOutputs {
            future_map: gpu.download(&future_map)?,
            waypoint_latents: gpu.download(&latents)?,
            u: gpu.download(&u)?,
        })
    }

    /// `phi(u)` for rows of `u [n, 4]`.
    pub fn encode(&self, gpu: &Gpu, u: &[f32]) -> Result<Vec<f32>, ModelError> {
        let n = u.len() / 4;
        let h = self.enc_in.forward(gpu, &gpu.input(u), n);
        gpu::activation::silu(gpu, &h);
        let e = self.enc_out.forward(gpu, &h, n);
        gpu::norm::layer_norm(
            gpu,
            &e,
            &self.enc_norm_weight,
            &self.enc_norm_bias,
            LAYER_NORM_EPS,
        );
        Ok(gpu.download(&e)?)
    }
}
