//! Random weights for benchmarks and tests at real model sizes, without a checkpoint file.

use half::{bf16, f16};
use rayon::prelude::*;

use super::{Weight, WeightDtype};

/// SplitMix64: a small, well-distributed generator; one stream per (seed, tensor name).
#[derive(Clone, Debug)]
pub struct SplitMix(pub u64);

impl SplitMix {
    /// The stream named `name` of `seed`.
    pub fn named(seed: u64, name: &str) -> Self {
        stream(seed, name, 0)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [-1, 1).
    pub fn uniform(&mut self) -> f32 {
        ((self.next_u64() >> 40) as f32 / (1u64 << 23) as f32) - 1.0
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in 0..n (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (((self.next_u64() >> 32) * n as u64) >> 32) as usize
    }

    /// A normal draw (Box-Muller).
    pub fn normal(&mut self) -> f32 {
        let u = (self.unit() + 1e-7).min(1.0);
        let v = self.unit();
        (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
    }
}

fn stream(seed: u64, name: &str, chunk: usize) -> SplitMix {
    let h = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    });
    SplitMix(seed ^ h ^ (chunk as u64).wrapping_mul(0xd6e8_feb8_6659_fd93))
}

/// Uniform values in `[-scale, scale)`, the same for the same seed and name on any machine.
pub fn uniform(seed: u64, name: &str, n: usize, scale: f32) -> Vec<f32> {
    const CHUNK: usize = 1 << 16;
    let mut out = vec![0.0f32; n];
    out.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(c, block)| {
            let mut rng = stream(seed, name, c);
            block.iter_mut().for_each(|v| *v = rng.uniform() * scale);
        });
    out
}

/// A random weight of `shape`: matrices with variance `1 / fan_in` (so activations stay of
/// order one through many layers), vectors in `[-0.1, 0.1)`.
pub fn random_weight(seed: u64, name: &str, shape: &[usize], dtype: WeightDtype) -> Weight {
    let n: usize = shape.iter().product();
    let fan_in: usize = shape[1..].iter().product();
    let scale = if shape.len() >= 2 {
        (3.0 / fan_in as f32).sqrt()
    } else {
        0.1
    };
    let values = uniform(seed, name, n, scale);
    match dtype {
        WeightDtype::F32 => Weight::from_f32(name, shape, &values),
        WeightDtype::BF16 => {
            let halves: Vec<bf16> = values.par_iter().map(|&v| bf16::from_f32(v)).collect();
            Weight::from_bf16(name, shape, &halves)
        }
        WeightDtype::F16 => {
            let halves: Vec<f16> = values.par_iter().map(|&v| f16::from_f32(v)).collect();
            Weight::from_f16(name, shape, &halves)
        }
    }
}
