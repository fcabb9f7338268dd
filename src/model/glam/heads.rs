//! GLaM's output heads and its frozen waypoint coder, after a query read on the same backend:
//! the map head over the visual queries, the waypoint head over the waypoint queries and the
//! decoder `rho`; only their small outputs leave the device.

use crate::backend::{Backend, Cpu};

use super::waypoint::WaypointCoder;
use crate::model::linear::Linear;
use crate::model::{GlamConfig, ModelError, Weights};

pub(crate) struct Heads<B: Backend = Cpu> {
    map_head: Linear<B>,
    waypoint_head: Linear<B>,
    pub coder: WaypointCoder<B>,
}

/// Outputs of the heads for one read: `[F*Q, D_f]`, `[F, D_w]`, and the waypoints `[F, 3]`.
pub(crate) struct HeadOutputs {
    pub future_map: Vec<f32>,
    pub waypoint_latents: Vec<f32>,
    pub waypoints: Vec<f32>,
}

impl Heads {
    /// Loads `map_head`, `waypoint_head` and the coder under `w` (the `glam.` tensors).
    pub fn new(cfg: &GlamConfig, hidden: usize, w: &Weights) -> Result<Self, ModelError> {
        Ok(Self {
            map_head: Linear::new(&w.pp("map_head"), cfg.d_f, hidden, true)?,
            waypoint_head: Linear::new(&w.pp("waypoint_head"), cfg.d_w, hidden, true)?,
            coder: WaypointCoder::new(cfg, w)?,
        })
    }

    pub fn on<B: Backend>(&self, b: &B) -> Heads<B> {
        Heads {
            map_head: self.map_head.on(b),
            waypoint_head: self.waypoint_head.on(b),
            coder: self.coder.on(b),
        }
    }
}

impl<B: Backend> Heads<B> {
    /// The heads over read hidden states `[visual + f, hidden]`: the first `visual` rows are
    /// visual queries, the last `f` waypoint queries.
    pub fn forward(
        &self,
        b: &B,
        hidden: &B::Tensor,
        visual: usize,
        f: usize,
    ) -> Result<HeadOutputs, ModelError> {
        let width = b.len(hidden) / (visual + f);
        let vis = b.slice(hidden, 0, visual * width);
        let way = b.slice(hidden, visual * width, f * width);
        let future_map = self.map_head.forward(b, &vis, visual);
        let latents = self.waypoint_head.forward(b, &way, f);
        let u = self.coder.decode(b, &latents, f);
        Ok(HeadOutputs {
            future_map: b.download(&future_map)?,
            waypoint_latents: b.download(&latents)?,
            waypoints: self.coder.to_waypoints(&b.download(&u)?),
        })
    }

    /// `phi(u)` for rows of `u [n, 4]`.
    pub fn encode(&self, b: &B, u: &[f32]) -> Result<Vec<f32>, ModelError> {
        let e = self.coder.encode(b, &b.input(u), u.len() / 4);
        Ok(b.download(&e)?)
    }
}
