//! Properties of the GLaM predictor that hold whatever its weights, and its input errors.

mod common;

use std::path::PathBuf;

use glam_engine::model::{Glam, GlamBatch, ModelError, Sample, Targets};

/// The visual prediction `[D_f]` at query `i` of a prediction.
fn at(p: &glam_engine::model::Prediction, i: usize, d_f: usize) -> &[f32] {
    &p.future_map[i * d_f..(i + 1) * d_f]
}

#[test]
fn padded_map_slots_change_nothing() {
    let (glam, batch) = common::glam_tiny();
    let mut s = batch.samples[0].clone();
    let d = glam.config.d_f;
    // Pad a few slots of every history step, then scribble over what they hold.
    for i in (0..s.map_mask.len()).step_by(5) {
        s.map_mask[i] = false;
    }
    let base = glam.predict(&s, &batch.query_coords[0]).unwrap();
    let mut other = s.clone();
    for i in 0..other.map_mask.len() {
        if !other.map_mask[i] {
            other.map_features[i * d..(i + 1) * d]
                .iter_mut()
                .for_each(|v| *v = 1e3 - *v);
            other.map_coords[i] = [i as i32 % 7, -3, 100_000];
        }
    }
    assert_eq!(glam.predict(&other, &batch.query_coords[0]).unwrap(), base);
}

#[test]
fn a_query_does_not_depend_on_the_other_queries() {
    let (glam, batch) = common::glam_tiny();
    let (s, coords) = (&batch.samples[1], &batch.query_coords[1]);
    let (f, d, d_w) = (glam.config.f, glam.config.d_f, glam.config.d_w);
    let q = coords.len() / f;
    let ctx = glam.context(s).unwrap();
    // Query `qi` of every horizon step of `coords` alone (Q = 1), read from the same context.
    let alone = |coords: &[[i32; 3]], qi: usize| {
        let q = coords.len() / f;
        let one: Vec<[i32; 3]> = (0..f).map(|g| coords[g * q + qi]).collect();
        glam.read(&ctx, &one).unwrap()
    };
    let close = |a: &[f32], b: &[f32], row: usize, what: &str| {
        let err = common::rel_err(a, b, row, None);
        assert!(err < 1e-6, "{what} differs by {err:.2e}");
    };
    let all = glam.read(&ctx, coords).unwrap();
    // Reversed order inside every horizon step.
    let reversed: Vec<[i32; 3]> = (0..f)
        .flat_map(|fi| coords[fi * q..(fi + 1) * q].iter().rev().copied())
        .collect();
    let rev = glam.read(&ctx, &reversed).unwrap();
    for qi in 0..q {
        let one = alone(coords, qi);
        for fi in 0..f {
            let i = fi * q + qi;
            close(
                at(&all, i, d),
                at(&one, fi, d),
                d,
                &format!("query ({fi}, {qi}) alone"),
            );
            let r = at(&rev, fi * q + (q - 1 - qi), d);
            close(
                at(&all, i, d),
                r,
                d,
                &format!("query ({fi}, {qi}) in reversed order"),
            );
        }
    }
    // The waypoint queries are the same whichever visual queries came along.
    close(
        &all.waypoint_latents,
        &rev.waypoint_latents,
        d_w,
        "waypoint latents",
    );
    // More queries than one pass takes: read in passes, each query still answered as alone.
    let many = glam_engine::model::READ_QUERIES * 2 + 37;
    let mut rng = glam_engine::tensor::random::SplitMix(5);
    let wide: Vec<[i32; 3]> = (0..f * many)
        .map(|_| [0; 3].map(|_| rng.range(-30.0, 30.0) as i32))
        .collect();
    let read = glam.read(&ctx, &wide).unwrap();
    assert_eq!(read.queries, many);
    for (fi, qi) in [(0, 0), (1, 255), (2, 256), (3, 300), (f - 1, many - 1)] {
        let one = alone(&wide, qi);
        let what = format!("query ({fi}, {qi}) of {many}");
        close(at(&read, fi * many + qi, d), at(&one, fi, d), d, &what);
    }
    close(
        &read.waypoint_latents,
        &all.waypoint_latents,
        d_w,
        "waypoint latents of a read in passes",
    );
}

#[test]
fn a_batch_equals_its_samples_and_repeats_bit_identically() {
    let (glam, batch) = common::glam_tiny();
    let together = glam
        .predict_batch(&batch.samples, &batch.query_coords)
        .unwrap();
    assert_eq!(
        together,
        glam.predict_batch(&batch.samples, &batch.query_coords)
            .unwrap()
    );
    for (b, p) in together.iter().enumerate() {
        assert_eq!(
            p,
            &glam
                .predict(&batch.samples[b], &batch.query_coords[b])
                .unwrap(),
            "sample {b}"
        );
    }
}

#[test]
fn samples_without_targets_are_reported_as_such() {
    let (glam, batch) = common::glam_tiny();
    let p = glam
        .predict(&batch.samples[0], &batch.query_coords[0])
        .unwrap();
    let f = glam.config.f;
    let mut t: Targets = batch.targets.as_ref().unwrap()[0].clone();
    t.target_mask.iter_mut().for_each(|m| *m = false);
    let s = glam.score(&p, &t).unwrap();
    assert!(s.loss_map.is_none() && s.loss_waypoint.is_some());
    assert_eq!(s.loss, s.loss_waypoint.map(|l| l * glam.config.lambda_w));
    t.waypoint_mask = vec![false; f];
    let s = glam.score(&p, &t).unwrap();
    assert!(s.loss.is_none() && s.translation_error_m.is_none() && s.heading_error_deg.is_none());
}

#[test]
fn masked_mse_and_waypoint_errors_match_closed_form() {
    use glam_engine::model::masked_mse;
    let pred = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    let target = [1.0, 0.0, 0.0, 0.0, 5.0, 9.0];
    // Rows 0 and 2 valid: (0 + 4 + 0 + 9) / (2 * 2).
    assert_eq!(
        masked_mse(&pred, &target, &[true, false, true], 2),
        Some(13.0 / 4.0)
    );
    assert_eq!(masked_mse(&pred, &target, &[false; 3], 2), None);
}

fn input_err(glam: &Glam, s: &Sample, q: &[[i32; 3]]) -> String {
    match glam.predict(s, q) {
        Err(ModelError::Input { name, reason }) => format!("{name}: {reason}"),
        other => panic!("expected an input error, got {other:?}"),
    }
}

#[test]
fn bad_samples_name_the_tensor() {
    let (glam, batch) = common::glam_tiny();
    let (s, q) = (&batch.samples[0], &batch.query_coords[0]);
    let mut bad = s.clone();
    bad.map_features[7] = f32::NAN;
    assert!(input_err(&glam, &bad, q).starts_with("map_features: non-finite value NaN"));
    let mut bad = s.clone();
    bad.map_coords[0] = [0, 500, 0];
    assert!(input_err(&glam, &bad, q).starts_with("map_coords: coordinate [0, 500, 0]"));
    let mut far = q.clone();
    far[3] = [-129, 0, 0];
    assert!(input_err(&glam, s, &far).starts_with("query_coords: coordinate [-129, 0, 0]"));
    assert!(input_err(&glam, s, &q[..q.len() - 1]).starts_with("query_coords: has"));
    let mut bad = s.clone();
    bad.map_features.pop();
    assert!(input_err(&glam, &bad, q).starts_with("map_features: has"));
    let mut empty = s.clone();
    empty.map_mask.iter_mut().for_each(|m| *m = false);
    empty.goal_mask.iter_mut().for_each(|m| *m = false);
    assert!(input_err(&glam, &empty, q).contains("empty context"));
    let mut bad = s.clone();
    bad.goal_ids[0] = 100_000;
    assert!(input_err(&glam, &bad, q).starts_with("goal_ids: id 100000"));
    // glam-tiny's config.json: max_position_embeddings 1024.
    let mut long = s.clone();
    long.goal_ids = (0..1024).map(|i| i % 100).collect();
    long.goal_mask = vec![true; 1024];
    let msg = input_err(&glam, &long, q);
    assert!(
        msg.starts_with("goal_ids: a context of") && msg.contains("max_position_embeddings 1024"),
        "{msg}"
    );
}

#[test]
fn cells_are_checked_against_the_token_order_version() {
    let (glam, batch) = common::glam_tiny();
    let (s, q) = (&batch.samples[0], &batch.query_coords[0]);
    let mut bad = s.clone();
    bad.map_cells = vec![[0, 0]; s.map_mask.len()];
    assert!(input_err(&glam, &bad, q).starts_with("map_cells: given to a token_order_version 1"));

    let dir = common::model_dir("glam-qwen3_5-v2");
    let v2 = Glam::load(&dir).unwrap();
    let input = common::fixtures().join("glam_cases/glam-qwen3_5-v2.batch.in.safetensors");
    let batch = GlamBatch::from_file(&input, &v2.config, None).unwrap();
    // Sample 1 pads about a third of its slots.
    let (s, q) = (&batch.samples[1], &batch.query_coords[1]);
    let mut bad = s.clone();
    bad.map_cells.clear();
    assert!(input_err(&v2, &bad, q).starts_with("map_cells: has 0 slots (H*N), expected 90"));
    let mut bad = s.clone();
    bad.map_cells[4] = [5, 0];
    let msg = input_err(&v2, &bad, q);
    assert!(
        msg.starts_with("map_cells: slot 4 has (level, kind) [5, 0], expected level 0..=4"),
        "{msg}"
    );
    let mut bad = s.clone();
    bad.map_cells[4] = [1, 2];
    assert!(input_err(&v2, &bad, q).starts_with("map_cells: slot 4 has (level, kind) [1, 2]"));
    // A padded slot's cell is inert, as its feature and coords are.
    let base = v2.predict(s, q).unwrap();
    let mut padded = s.clone();
    let i = padded
        .map_mask
        .iter()
        .position(|m| !m)
        .expect("the case pads slots");
    padded.map_cells[i] = [255, 255];
    assert_eq!(v2.predict(&padded, q).unwrap(), base);
    // ... and a valid slot's cell is read: another level changes the prediction.
    let mut other = s.clone();
    let j = other.map_mask.iter().position(|&m| m).unwrap();
    other.map_cells[j][0] = (other.map_cells[j][0] + 1) % 5;
    assert_ne!(v2.predict(&other, q).unwrap(), base);
}

#[test]
fn bad_input_files_name_file_and_tensor() {
    use glam_engine::tensor::{read_tensors, write_tensors, OutTensor, Tensor};
    let (glam, _) = common::glam_tiny();
    let src =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/glam-tiny/example.in.safetensors");
    let tensors = read_tensors(&src).unwrap();
    let path = std::env::temp_dir().join(format!("glam-bad-{}.safetensors", std::process::id()));
    // Rewrite the example with map_features one slot short.
    let mut f32s: Vec<(String, Tensor)> = vec![];
    for (name, t) in &tensors {
        let data: Vec<f32> = match t.to_f32() {
            Ok(x) => x.data,
            Err(_) => t.to_i64().unwrap().data.iter().map(|&v| v as f32).collect(),
        };
        let mut shape = t.shape.clone();
        let mut data = data;
        if name == "map_features" {
            shape[1] -= 1;
            data.truncate(shape.iter().product());
        }
        f32s.push((name.clone(), Tensor::new(&shape, data)));
    }
    let out: Vec<(String, OutTensor)> = f32s
        .iter()
        .map(|(n, t)| (n.clone(), OutTensor::F32(t)))
        .collect();
    write_tensors(&path, &out).unwrap();
    let msg = GlamBatch::from_file(&path, &glam.config, None)
        .err()
        .expect("a short map_features is refused")
        .to_string();
    assert!(
        msg.contains(&*path.to_string_lossy())
            && msg.contains("map_features")
            && msg.contains("expected [4, 256, 32]"),
        "{msg}"
    );
}

#[test]
fn one_model_predicts_from_many_threads_as_from_one() {
    fn shared<T: Send + Sync>() {}
    shared::<Glam>();
    shared::<glam_engine::memory::Memory>();
    let (glam, batch) = common::glam_tiny();
    let alone = glam
        .predict_batch(&batch.samples, &batch.query_coords)
        .unwrap();
    let glam = std::sync::Arc::new(glam);
    let batch = std::sync::Arc::new(batch);
    let threads: Vec<_> = (0..4)
        .map(|t| {
            let (glam, batch) = (glam.clone(), batch.clone());
            std::thread::spawn(move || {
                // Each thread takes the samples in its own order.
                let n = batch.samples.len();
                (0..n)
                    .map(|i| (i + t) % n)
                    .map(|i| {
                        (
                            i,
                            glam.predict(&batch.samples[i], &batch.query_coords[i])
                                .unwrap(),
                        )
                    })
                    .collect::<Vec<_>>()
            })
        })
        .collect();
    for t in threads {
        for (i, p) in t.join().unwrap() {
            assert_eq!(p, alone[i], "sample {i}: bit for bit as on one thread");
        }
    }
}
