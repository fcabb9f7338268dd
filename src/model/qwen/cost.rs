//! What one backbone forward costs in floating-point operations, counted from the config:
//! linear layers, causal attention scores and values, and the chunked delta rule.

use crate::backend::cpu::delta_rule::CHUNK;

use crate::model::{BackboneConfig, Family, LayerKind};

impl BackboneConfig {
    /// FLOPs (multiply and add counted apart) of a forward over `batch` sequences of `seq`
    /// tokens, without the LM head.
    pub fn forward_flops(&self, batch: usize, seq: usize) -> f64 {
        let (h, i, d) = (
            self.hidden_size as f64,
            self.intermediate_size as f64,
            self.head_dim as f64,
        );
        let (t, b) = (seq as f64, batch as f64);
        let mlp = 3.0 * h * i;
        let mut per_seq = 0.0;
        for kind in &self.layer_types {
            let (heads, kv) = (
                self.num_attention_heads as f64,
                self.num_key_value_heads as f64,
            );
            per_seq += 2.0 * t * mlp;
            match kind {
                LayerKind::FullAttention => {
                    let q_width = heads
                        * d
                        * if self.family == Family::Qwen3_5 {
                            2.0
                        } else {
                            1.0
                        };
                    per_seq += 2.0 * t * h * (q_width + 2.0 * kv * d + heads * d);
                    // Scores and weighted values over the causal triangle.
                    per_seq += 2.0 * 2.0 * heads * d * t * (t + 1.0) / 2.0;
                }
                LayerKind::LinearAttention => {
                    let Some(lin) = &self.linear else { continue };
                    let (dk, dv) = (lin.key_head_dim as f64, lin.value_head_dim as f64);
                    let (nk, nv) = (lin.num_key_heads as f64, lin.num_value_heads as f64);
                    let proj =
                        h * (2.0 * nk * dk + nv * dv) + h * nv * dv + 2.0 * h * nv + nv * dv * h;
                    per_seq += 2.0 * t * proj;
                    let c = CHUNK as f64;
                    // Per chunk: k·k, q·k, two triangular solves, W S, (q e^cum) S, intra v, state update.
                    let chunk = 2.0
                        * (2.0 * c * c * dk
                            + c * c * (dk + dv) / 2.0
                            + 3.0 * c * dk * dv
                            + c * c * dv);
                    per_seq += nv * (t / c).ceil() * chunk;
                }
            }
        }
        b * per_seq
    }
}
