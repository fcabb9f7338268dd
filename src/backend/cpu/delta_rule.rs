//! The gated delta rule of Gated DeltaNet for one head, in its two equivalent forms:
//! the chunked (UT-transform) form for prefill and the recurrent step.
//!
//! With state `S [dk, dv]`, per token: `S <- e^g S`, `delta = beta (v - Sᵀ k)`,
//! `S <- S + k deltaᵀ`, `o = Sᵀ q`. Queries and keys come in L2-normalised and the
//! queries already scaled by `dk^-1/2`.

use multiversion::multiversion;

use super::activation::exp;
use super::matmul::{matmul, Mat};

/// Tokens per chunk of the chunked form (the value `transformers` uses).
pub const CHUNK: usize = 64;

/// Where the heads sit in the conv output rows `[*, conv_dim]`: q then k (`nk * dk` each, already
/// L2-normed), then v (`nv * dv`).
#[derive(Clone, Copy, Debug)]
pub struct DeltaLayout {
    pub nk: usize,
    pub nv: usize,
    pub dk: usize,
    pub dv: usize,
}

/// Sizes of one head.
#[derive(Clone, Copy, Debug)]
pub struct HeadDims {
    pub seq: usize,
    pub dk: usize,
    pub dv: usize,
}

/// One head's inputs, token-major: `q, k: [T, dk]`, `v: [T, dv]`, `g, beta: [T]`.
pub struct HeadInputs<'a> {
    pub q: &'a [f32],
    pub k: &'a [f32],
    pub v: &'a [f32],
    pub g: &'a [f32],
    pub beta: &'a [f32],
}

/// Runs the recurrence from `state` (`[dk, dv]`, updated in place) over all tokens, one step at a
/// time, writing `out [T, dv]`. The definition the chunked form is checked against.
pub fn recurrent(x: &HeadInputs, dims: HeadDims, state: &mut [f32], out: &mut [f32]) {
    let HeadDims { seq, dk, dv } = dims;
    for t in 0..seq {
        step(
            &x.q[t * dk..(t + 1) * dk],
            &x.k[t * dk..(t + 1) * dk],
            &x.v[t * dv..(t + 1) * dv],
            x.g[t],
            x.beta[t],
            state,
            &mut out[t * dv..(t + 1) * dv],
        );
    }
}

/// One recurrent step: updates `state [dk, dv]` in place and writes `o [dv]`.
#[multiversion(targets = "simd")]
pub fn step(q: &[f32], k: &[f32], v: &[f32], g: f32, beta: f32, state: &mut [f32], o: &mut [f32]) {
    let dv = v.len();
    let decay = exp(g);
    state.iter_mut().for_each(|s| *s *= decay);
    let mut delta = v.to_vec();
    for (row, &ki) in state.chunks_exact(dv).zip(k) {
        for (d, s) in delta.iter_mut().zip(row) {
            *d -= s * ki;
        }
    }
    delta.iter_mut().for_each(|d| *d *= beta);
    o.fill(0.0);
    for ((row, &ki), &qi) in state.chunks_exact_mut(dv).zip(k).zip(q) {
        for ((s, d), ov) in row.iter_mut().zip(&delta).zip(o.iter_mut()) {
            *s += ki * d;
            *ov += *s * qi;
        }
    }
}

/// The chunked form: the same outputs and final `state` as [`recurrent`], computed a chunk of
/// [`CHUNK`] tokens at a time with a unit lower-triangular solve inside each chunk and GEMMs for
/// everything that touches the state.
#[multiversion(targets = "simd")]
pub fn chunked(x: &HeadInputs, dims: HeadDims, state: &mut [f32], out: &mut [f32]) {
    let HeadDims { seq, dk, dv } = dims;
    let mut kk = vec![0.0f32; CHUNK * CHUNK];
    let mut qk = vec![0.0f32; CHUNK * CHUNK];
    let mut u = vec![0.0f32; CHUNK * dv];
    let mut w = vec![0.0f32; CHUNK * dk];
    let mut ws = vec![0.0f32; CHUNK * dv];
    let mut qd = vec![0.0f32; CHUNK * dk];
    let mut kd = vec![0.0f32; CHUNK * dk];
    let mut cum = [0.0f32; CHUNK];
    for t0 in (0..seq).step_by(CHUNK) {
        let c = CHUNK.min(seq - t0);
        let (qc, kc) = (&x.q[t0 * dk..(t0 + c) * dk], &x.k[t0 * dk..(t0 + c) * dk]);
        let vc = &x.v[t0 * dv..(t0 + c) * dv];
        let (gc, bc) = (&x.g[t0..t0 + c], &x.beta[t0..t0 + c]);
        let mut acc = 0.0f32;
        for i in 0..c {
            acc += gc[i];
            cum[i] = acc;
        }
        // 1. Pairwise products inside the chunk: k_i·k_j and q_i·k_j.
        matmul(
            c,
            c,
            dk,
            Mat::rows(kc, dk),
            Mat::transposed(kc, dk),
            &mut kk,
            c,
            false,
            false,
        );
        matmul(
            c,
            c,
            dk,
            Mat::rows(qc, dk),
            Mat::transposed(kc, dk),
            &mut qk,
            c,
            false,
            false,
        );
        // 2. Decay them: A_ij = beta_i k_i·k_j e^(cum_i - cum_j) for j < i; intra_ij likewise
        //    with q_i·k_j for j <= i.
        for i in 0..c {
            for j in 0..c {
                let decay = if j <= i { exp(cum[i] - cum[j]) } else { 0.0 };
                kk[i * c + j] = if j < i {
                    bc[i] * kk[i * c + j] * decay
                } else {
                    0.0
                };
                qk[i * c + j] *= decay;
            }
        }
        // 3. Solve (I + A) U = beta V and (I + A) W = beta e^cum K by forward substitution.
        for i in 0..c {
            let (done, row) = u.split_at_mut(i * dv);
            let row = &mut row[..dv];
            for (r, &vv) in row.iter_mut().zip(&vc[i * dv..(i + 1) * dv]) {
                *r = bc[i] * vv;
            }
            let (wdone, wrow) = w.split_at_mut(i * dk);
            let wrow = &mut wrow[..dk];
            let scale = bc[i] * exp(cum[i]);
            for (r, &kv) in wrow.iter_mut().zip(&kc[i * dk..(i + 1) * dk]) {
                *r = kv * scale;
            }
            for j in 0..i {
                let a = kk[i * c + j];
                if a != 0.0 {
                    row.iter_mut()
                        .zip(&done[j * dv..(j + 1) * dv])
                        .for_each(|(r, p)| *r -= a * p);
                    wrow.iter_mut()
                        .zip(&wdone[j * dk..(j + 1) * dk])
                        .for_each(|(r, p)| *r -= a * p);
                }
            }
        }
        // 4. New values against the carried state: v_new = U - W S.
        matmul(
            c,
            dv,
            dk,
            Mat::rows(&w, dk),
            Mat::rows(state, dv),
            &mut ws,
            dv,
            false,
            false,
        );
        u[..c * dv].iter_mut().zip(&ws).for_each(|(a, b)| *a -= b);
        // 5. Outputs: (q e^cum) S + intra v_new.
        for i in 0..c {
            let e = exp(cum[i]);
            let last = exp(cum[c - 1] - cum[i]);
            for j in 0..dk {
                qd[i * dk + j] = qc[i * dk + j] * e;
                kd[i * dk + j] = kc[i * dk + j] * last;
            }
        }
        let oc = &mut out[t0 * dv..(t0 + c) * dv];
        matmul(
            c,
            dv,
            dk,
            Mat::rows(&qd, dk),
            Mat::rows(state, dv),
            oc,
            dv,
            false,
            false,
        );
        matmul(
            c,
            dv,
            c,
            Mat::rows(&qk, c),
            Mat::rows(&u, dv),
            oc,
            dv,
            true,
            false,
        );
        // 6. Carry the state: S = e^cum_last S + (k e^(cum_last - cum))ᵀ v_new.
        let chunk_decay = exp(cum[c - 1]);
        state.iter_mut().for_each(|s| *s *= chunk_decay);
        matmul(
            dk,
            dv,
            c,
            Mat::transposed(&kd, dk),
            Mat::rows(&u, dv),
            state,
            dv,
            true,
            false,
        );
    }
}

/// The query read of docs/design.md section 2: each of `M` tokens takes one step from the same
/// state `S [dk, dv]`, alone, and the state is left unchanged:
/// `o_i = e^g_i Sᵀ q_i + delta_i (k_i · q_i)`, `delta_i = beta_i (v_i - e^g_i Sᵀ k_i)`.
/// `q, k: [M, dk]`, `v, out: [M, dv]`, `g, beta: [M]`. The two products with `S` are GEMMs
/// shared by all tokens.
pub fn read(x: &HeadInputs, dims: HeadDims, state: &[f32], out: &mut [f32]) {
    let HeadDims { seq: m, dk, dv } = dims;
    let mut sk = vec![0.0f32; m * dv];
    matmul(
        m,
        dv,
        dk,
        Mat::rows(x.q, dk),
        Mat::rows(state, dv),
        out,
        dv,
        false,
        false,
    );
    matmul(
        m,
        dv,
        dk,
        Mat::rows(x.k, dk),
        Mat::rows(state, dv),
        &mut sk,
        dv,
        false,
        false,
    );
    read_combine(x, dk, dv, &sk, out);
}

#[multiversion(targets = "simd")]
fn read_combine(x: &HeadInputs, dk: usize, dv: usize, sk: &[f32], out: &mut [f32]) {
    for (i, (o, skr)) in out
        .chunks_exact_mut(dv)
        .zip(sk.chunks_exact(dv))
        .enumerate()
    {
        let e = exp(x.g[i]);
        let (q, k) = (&x.q[i * dk..(i + 1) * dk], &x.k[i * dk..(i + 1) * dk]);
        let kq: f32 = k.iter().zip(q).map(|(a, b)| a * b).sum();
        for ((ov, &skv), &vv) in o.iter_mut().zip(skr).zip(&x.v[i * dv..(i + 1) * dv]) {
            let delta = x.beta[i] * (vv - e * skv);
            *ov = e * *ov + delta * kq;
        }
    }
}
