//! Properties of the backbone that hold whatever the weights: padding is inert, batching and
//! repetition change nothing.

mod common;

use common::model_dir;
use glam_engine::model::{Backbone, BackboneInput};
use glam_engine::tensor::IntTensor;

/// How far one computation may differ from itself at another batch or sequence shape: the f32
/// GEMM blocks its sums by the number of rows, and its kernels by the CPU, so rows agree to
/// rounding, not bit for bit. An AVX2 machine measured up to 2.5e-6.
const ROUNDING: f64 = 1e-5;

fn ids(seed: u64, n: usize, vocab: usize) -> Vec<i64> {
    glam_engine::tensor::random::uniform(seed, "ids", n, 1.0)
        .iter()
        .map(|u| ((u + 1.0) * 0.5 * vocab as f32) as i64 % vocab as i64)
        .collect()
}

fn hidden(model: &Backbone, input: &BackboneInput) -> Vec<f32> {
    model
        .forward(input, false, false)
        .unwrap()
        .last_hidden_state
        .data
}

#[test]
fn padded_tokens_never_change_valid_ones() {
    for name in ["qwen3-tiny", "qwen3_5-tiny"] {
        let model = Backbone::load(&model_dir(name)).unwrap();
        let (v, h) = (model.config.vocab_size, model.config.hidden_size);
        let seq = 90;
        // Row 0 left-padded by 11, row 1 right-padded by 17.
        let mask: Vec<i64> = (0..2 * seq)
            .map(|i| i64::from(!((i < 11) || (i >= 2 * seq - 17))))
            .collect();
        let base = ids(1, 2 * seq, v);
        let mut other = base.clone();
        for (i, id) in other.iter_mut().enumerate() {
            if mask[i] == 0 {
                *id = (*id + 37) % v as i64;
            }
        }
        let run = |ids: Vec<i64>| {
            let mut input = BackboneInput::ids(IntTensor::new(&[2, seq], ids));
            input.attention_mask = Some(IntTensor::new(&[2, seq], mask.clone()));
            hidden(&model, &input)
        };
        let (a, b) = (run(base), run(other));
        for (t, (ra, rb)) in a.chunks(h).zip(b.chunks(h)).enumerate() {
            if mask[t] == 1 {
                assert_eq!(
                    ra, rb,
                    "{name}: valid token {t} changed when only padded tokens changed"
                );
            }
        }
    }
}

#[test]
fn right_padding_equals_the_unpadded_sequence() {
    for name in ["qwen3-tiny", "qwen3_5-tiny"] {
        let model = Backbone::load(&model_dir(name)).unwrap();
        let (v, h) = (model.config.vocab_size, model.config.hidden_size);
        let (seq, valid) = (100, 70);
        let row = ids(2, seq, v);
        let mut padded = BackboneInput::ids(IntTensor::new(&[1, seq], row.clone()));
        padded.attention_mask = Some(IntTensor::new(
            &[1, seq],
            (0..seq).map(|t| i64::from(t < valid)).collect(),
        ));
        let alone = BackboneInput::ids(IntTensor::new(&[1, valid], row[..valid].to_vec()));
        let (a, b) = (hidden(&model, &padded), hidden(&model, &alone));
        let err = common::rel_err(&a[..valid * h], &b, h, None);
        assert!(
            err < 1e-6,
            "{name}: right-padded rows differ from the sequence alone by {err:.2e}"
        );
    }
}

#[test]
fn a_batch_equals_its_rows_one_by_one_and_repeats_bit_identically() {
    for name in ["qwen3-tiny", "qwen3_5-tiny", "qwen3_5-text-bf16"] {
        let model = Backbone::load(&model_dir(name)).unwrap();
        let (v, h) = (model.config.vocab_size, model.config.hidden_size);
        let (batch, seq) = (3, 77);
        let all = ids(3, batch * seq, v);
        let input = BackboneInput::ids(IntTensor::new(&[batch, seq], all.clone()));
        let together = hidden(&model, &input);
        assert_eq!(
            together,
            hidden(&model, &input),
            "{name}: two runs of the same input differ"
        );
        for b in 0..batch {
            let one = BackboneInput::ids(IntTensor::new(
                &[1, seq],
                all[b * seq..(b + 1) * seq].to_vec(),
            ));
            let alone = hidden(&model, &one);
            let err = common::rel_err(&together[b * seq * h..(b + 1) * seq * h], &alone, h, None);
            assert!(
                err < ROUNDING,
                "{name}: row {b} of the batch differs from it alone by {err:.2e}"
            );
        }
    }
}

/// A query read equals running the context plus that one query as a single causal sequence and
/// taking its last position; queries read together equal queries read one at a time.
#[test]
fn query_read_equals_the_query_appended_to_the_context() {
    use glam_engine::model::Tokens;
    use glam_engine::tensor::random::uniform;
    use glam_engine::tensor::Tensor;
    for name in ["qwen3-tiny", "qwen3_5-tiny"] {
        let mut model = Backbone::load(&model_dir(name)).unwrap();
        if model.config.mrope_section.is_none() {
            model.set_mrope_section([3, 3, 2]);
        }
        let h = model.config.hidden_size;
        let (t, m) = (70, 5);
        let ctx = uniform(11, "ctx", t * h, 1.0);
        let queries = uniform(12, "queries", m * h, 1.0);
        let row = |seed: u64, n: usize| -> Vec<i64> {
            uniform(seed, "pos", n, 1.0)
                .iter()
                .map(|u| (u * 30.0) as i64)
                .collect()
        };
        let ctx_pos = [row(1, t), row(2, t), row(3, t)];
        let q_pos = [row(4, m), row(5, m), row(6, m)];
        let cache = model
            .prefill(&ctx, [&ctx_pos[0], &ctx_pos[1], &ctx_pos[2]])
            .unwrap();
        let together = model
            .read(&cache, &queries, [&q_pos[0], &q_pos[1], &q_pos[2]])
            .unwrap();
        for i in 0..m {
            let alone = model
                .read(
                    &cache,
                    &queries[i * h..(i + 1) * h],
                    [&q_pos[0][i..=i], &q_pos[1][i..=i], &q_pos[2][i..=i]],
                )
                .unwrap();
            let err = common::rel_err(&together[i * h..(i + 1) * h], &alone, h, None);
            assert!(
                err < ROUNDING,
                "{name}: query {i} read with others differs from alone by {err:.2e}"
            );
            let mut seq = ctx.clone();
            seq.extend_from_slice(&queries[i * h..(i + 1) * h]);
            let pos: Vec<i64> = (0..3)
                .flat_map(|r| ctx_pos[r].iter().copied().chain([q_pos[r][i]]))
                .collect();
            let input = BackboneInput {
                tokens: Tokens::Embeds(Tensor::new(&[1, t + 1, h], seq)),
                attention_mask: None,
                position_ids: Some(IntTensor::new(&[3, 1, t + 1], pos)),
            };
            let full = hidden(&model, &input);
            let err = common::rel_err(&together[i * h..(i + 1) * h], &full[t * h..], h, None);
            assert!(
                err < 1e-5,
                "{name}: query {i} read differs from the appended sequence by {err:.2e}"
            );
        }
    }
}

#[test]
fn a_cache_is_read_only_by_the_model_that_made_it() {
    let a = Backbone::load(&model_dir("qwen3_5-tiny")).unwrap();
    let b = Backbone::load(&model_dir("qwen3_5-tiny")).unwrap();
    let h = a.config.hidden_size;
    let pos: Vec<i64> = (0..5).collect();
    let cache = a.prefill(&vec![0.5; 5 * h], [&pos, &pos, &pos]).unwrap();
    assert!(a.read(&cache, &vec![0.1; h], [&[5], &[5], &[5]]).is_ok());
    let msg = b
        .read(&cache, &vec![0.1; h], [&[5], &[5], &[5]])
        .unwrap_err()
        .to_string();
    assert!(msg.contains("made by another model"), "{msg}");
}
