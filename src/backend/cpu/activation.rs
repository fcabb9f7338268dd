//! Pointwise activations. `exp` is a branch-free polynomial that the compiler vectorises (the
//! libm call does not), accurate to about one ulp; the rest build on it.

use multiversion::multiversion;
use rayon::prelude::*;

/// Elements per parallel task of a pointwise op.
const PAR_CHUNK: usize = 1 << 14;

/// `e^x` in f32: `x = n ln2 + r`, `|r| <= ln2 / 2`, a degree-6 polynomial for `e^r` (Cephes
/// `expf`) and `2^n` from the exponent bits. Below -87.3 the result is 0, above 88.7 it is
/// `e^88.7`; the relative error elsewhere is under 2e-7.
#[inline]
pub fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // Adding 1.5 * 2^23 rounds to the nearest integer without a libm call.
    const ROUND: f32 = 12_582_912.0;
    let xc = x.clamp(-87.3, 88.7);
    let rounded = xc * LOG2E + ROUND;
    let n = rounded - ROUND;
    let r = xc - n * LN2_HI - n * LN2_LO;
    let r2 = r * r;
    let p = ((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r
        + 1.666_666_5e-1)
        * r
        + 0.5;
    let e = p * r2 + r + 1.0;
    // `n` as an integer from the low mantissa bits of `rounded`: integer arithmetic that
    // vectorises, where the saturating `n as i32` kept the loops that call this scalar.
    let n_int = rounded.to_bits().wrapping_sub(ROUND.to_bits());
    let scale = f32::from_bits(n_int.wrapping_add(127) << 23);
    if x < -87.3 {
        0.0
    } else {
        e * scale
    }
}

#[inline]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

#[inline]
pub fn silu(x: f32) -> f32 {
    x * sigmoid(x)
}

/// `softplus` with PyTorch's defaults (beta 1, linear above a threshold of 20).
#[inline]
pub fn softplus(x: f32) -> f32 {
    if x > 20.0 {
        x
    } else {
        x.exp().ln_1p()
    }
}

/// `gate = silu(gate) * up`, the SwiGLU of the MLP.
pub fn swiglu(gate: &mut [f32], up: &[f32]) {
    gate.par_chunks_mut(PAR_CHUNK)
        .zip(up.par_chunks(PAR_CHUNK))
        .for_each(|(g, u)| swiglu_block(g, u));
}

// Pointwise loops are compiled for the widest vector unit found at run time (multiversion).
#[multiversion(targets = "simd")]
fn swiglu_block(gate: &mut [f32], up: &[f32]) {
    for (g, u) in gate.iter_mut().zip(up) {
        *g = silu(*g) * u;
    }
}

/// `x = x * sigmoid(gate)`, the output gate of Qwen3.5 attention.
pub fn sigmoid_gate(x: &mut [f32], gate: &[f32]) {
    x.par_chunks_mut(PAR_CHUNK)
        .zip(gate.par_chunks(PAR_CHUNK))
        .for_each(|(x, g)| sigmoid_gate_block(x, g));
}

#[multiversion(targets = "simd")]
fn sigmoid_gate_block(x: &mut [f32], gate: &[f32]) {
    for (x, g) in x.iter_mut().zip(gate) {
        *x *= sigmoid(*g);
    }
}

/// `x = silu(x)` in place.
#[multiversion(targets = "simd")]
pub fn silu_inplace(x: &mut [f32]) {
    x.iter_mut().for_each(|v| *v = silu(*v));
}

/// The GELU forms of the encoders' MLPs, by their `hidden_act` names in `config.json`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gelu {
    /// `gelu_pytorch_tanh` (SigLIP): `x/2 (1 + tanh(sqrt(2/pi) (x + 0.044715 x^3)))`.
    Tanh,
    /// `gelu` (some CLIPs): `x/2 (1 + erf(x / sqrt 2))`.
    Erf,
    /// `quick_gelu` (OpenAI's CLIP): `x sigmoid(1.702 x)`.
    Quick,
}

/// `tanh` through [`exp`] (vectorises; exact at the saturated ends, where `exp` overflows).
#[inline(always)]
fn tanh(y: f32) -> f32 {
    1.0 - 2.0 / (exp(2.0 * y) + 1.0)
}

/// `erf` by Abramowitz and Stegun 7.1.26: absolute error under 1.5e-7.
#[inline(always)]
fn erf(x: f32) -> f32 {
    let a = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * a);
    let poly = ((((1.061_405_4 * t - 1.453_152_1) * t + 1.421_413_8) * t - 0.284_496_74) * t
        + 0.254_829_6)
        * t;
    (1.0 - poly * exp(-a * a)).copysign(x)
}

#[inline(always)]
pub fn gelu(x: f32, kind: Gelu) -> f32 {
    match kind {
        Gelu::Tanh => {
            const C: f32 = 0.797_884_6; // sqrt(2 / pi)
            0.5 * x * (1.0 + tanh(C * (x + 0.044_715 * x * x * x)))
        }
        Gelu::Erf => 0.5 * x * (1.0 + erf(x * std::f32::consts::FRAC_1_SQRT_2)),
        Gelu::Quick => x * sigmoid(1.702 * x),
    }
}

/// `x = gelu(x)` in place.
pub fn gelu_inplace(x: &mut [f32], kind: Gelu) {
    x.par_chunks_mut(PAR_CHUNK)
        .for_each(|x| gelu_block(x, kind));
}

// One loop per form, so that each is vectorised with its form inlined.
#[multiversion(targets = "simd")]
fn gelu_block(x: &mut [f32], kind: Gelu) {
    match kind {
        Gelu::Tanh => x.iter_mut().for_each(|v| *v = gelu(*v, Gelu::Tanh)),
        Gelu::Erf => x.iter_mut().for_each(|v| *v = gelu(*v, Gelu::Erf)),
        Gelu::Quick => x.iter_mut().for_each(|v| *v = gelu(*v, Gelu::Quick)),
    }
}
