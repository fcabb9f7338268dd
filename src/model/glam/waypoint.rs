//! The frozen waypoint coder of paper eq. 3-4: `u = [clip(dx/s_x), clip(dy/s_y), sin dθ, cos dθ]`,
//! encoder `phi: Linear(4, d_a) -> SiLU -> Linear(d_a, D_w) -> LayerNorm`, decoder
//! `rho: Linear(D_w, d_a) -> SiLU -> Linear(d_a, 4)`.

use crate::backend::{Backend, Cpu};

use crate::model::linear::Linear;
use crate::model::{GlamConfig, ModelError, Weights};

/// `nn.LayerNorm`'s default epsilon.
const LAYER_NORM_EPS: f32 = 1e-5;

pub struct WaypointCoder<B: Backend = Cpu> {
    enc_in: Linear<B>,
    enc_out: Linear<B>,
    enc_norm_weight: B::Tensor,
    enc_norm_bias: B::Tensor,
    dec_in: Linear<B>,
    dec_out: Linear<B>,
    s_x: f32,
    s_y: f32,
}

impl WaypointCoder {
    /// Loads `waypoint_encoder.{0,2,3}` and `waypoint_decoder.{0,2}` (indices of `nn.Sequential`).
    pub fn new(cfg: &GlamConfig, w: &Weights) -> Result<Self, ModelError> {
        let (enc, dec) = (w.pp("waypoint_encoder"), w.pp("waypoint_decoder"));
        Ok(Self {
            enc_in: Linear::new(&enc.pp(0), cfg.d_a, 4, true)?,
            enc_out: Linear::new(&enc.pp(2), cfg.d_w, cfg.d_a, true)?,
            enc_norm_weight: enc.pp(3).get_f32("weight", &[cfg.d_w])?,
            enc_norm_bias: enc.pp(3).get_f32("bias", &[cfg.d_w])?,
            dec_in: Linear::new(&dec.pp(0), cfg.d_a, cfg.d_w, true)?,
            dec_out: Linear::new(&dec.pp(2), 4, cfg.d_a, true)?,
            s_x: cfg.s_x,
            s_y: cfg.s_y,
        })
    }

    pub(crate) fn on<B: Backend>(&self, b: &B) -> WaypointCoder<B> {
        WaypointCoder {
            enc_in: self.enc_in.on(b),
            enc_out: self.enc_out.on(b),
            enc_norm_weight: b.upload(&self.enc_norm_weight),
            enc_norm_bias: b.upload(&self.enc_norm_bias),
            dec_in: self.dec_in.on(b),
            dec_out: self.dec_out.on(b),
            s_x: self.s_x,
            s_y: self.s_y,
        }
    }
}

impl<B: Backend> WaypointCoder<B> {
    /// `u` of a robot-centric waypoint `(dx, dy, dθ)`.
    pub fn normalize(&self, wp: [f32; 3]) -> [f32; 4] {
        [
            (wp[0] / self.s_x).clamp(-1.0, 1.0),
            (wp[1] / self.s_y).clamp(-1.0, 1.0),
            wp[2].sin(),
            wp[2].cos(),
        ]
    }

    /// `phi(u)` for rows of `u [n, 4]` -> `[n, D_w]`.
    pub fn encode(&self, b: &B, u: &B::Tensor, n: usize) -> B::Tensor {
        let mut h = self.enc_in.forward(b, u, n);
        b.silu(&mut h);
        let mut e = self.enc_out.forward(b, &h, n);
        b.layer_norm(
            &mut e,
            &self.enc_norm_weight,
            &self.enc_norm_bias,
            LAYER_NORM_EPS,
        );
        e
    }

    /// `rho(e)` for rows of latents `[n, D_w]`: the decoded `u [n, 4]`.
    pub fn decode(&self, b: &B, latents: &B::Tensor, n: usize) -> B::Tensor {
        let mut h = self.dec_in.forward(b, latents, n);
        b.silu(&mut h);
        self.dec_out.forward(b, &h, n)
    }

    /// Decoded `u [n, 4]` to waypoints `[n, 3]`: `(u0 s_x, u1 s_y, atan2(u2, u3))`.
    pub fn to_waypoints(&self, u: &[f32]) -> Vec<f32> {
        u.chunks_exact(4)
            .flat_map(|u| [u[0] * self.s_x, u[1] * self.s_y, u[2].atan2(u[3])])
            .collect()
    }
}
