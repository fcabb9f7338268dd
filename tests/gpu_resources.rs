//! The GPU's steady state: a prediction whose shapes were seen before creates no buffer and no
//! bind group, reused buffers change no output, and a dropped model's buffers are let go.

mod common;

use std::path::PathBuf;
use std::sync::Arc;

use glam::backend::gpu::{Gpu, GpuStats};
use glam::model::{Glam, GlamBatch, Prediction, Sample};

/// Relative error of f32 weights on the GPU against the CPU (the parity tests' bound).
const TOL: f64 = 1e-5;

fn device() -> Option<Arc<Gpu>> {
    match Gpu::new(true) {
        Ok(mut g) => {
            g.set_f16_weights(false);
            Some(Arc::new(g))
        }
        Err(e) => {
            assert!(
                std::env::var_os("GLAM_REQUIRE_GPU").is_none(),
                "GLAM_REQUIRE_GPU is set but there is no GPU adapter: {e}"
            );
            eprintln!("skipped: {e}");
            None
        }
    }
}

fn tiny() -> (Glam, GlamBatch) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/glam-tiny");
    let glam = Glam::load(&dir).unwrap();
    let batch =
        GlamBatch::from_file(&dir.join("example.in.safetensors"), &glam.config, None).unwrap();
    (glam, batch)
}

/// Samples whose contexts have many different lengths: the example's first sample with more
/// and more of its map slots padded, as a growing map in an episode gives.
fn growing(s: &Sample) -> Vec<Sample> {
    (0..6)
        .map(|k| {
            let mut s = s.clone();
            for (i, m) in s.map_mask.iter_mut().enumerate() {
                *m &= (i * 7 + k) % 6 >= k;
            }
            s
        })
        .collect()
}

fn outputs(p: &Prediction) -> Vec<f32> {
    [&p.future_map[..], &p.waypoint_latents, &p.waypoints].concat()
}

fn made(before: GpuStats, after: GpuStats) -> (u64, u64) {
    (
        after.buffers_created - before.buffers_created,
        after.bind_groups_created - before.bind_groups_created,
    )
}

#[test]
fn predictions_seen_before_create_nothing_on_the_device_and_match_the_cpu() {
    let Some(gpu) = device() else { return };
    let (cpu, batch) = tiny();
    let (mut glam, _) = tiny();
    glam.use_gpu(gpu.clone());
    let samples = growing(&batch.samples[0]);
    let queries = &batch.query_coords[0];
    let pass = || -> Vec<Vec<f32>> {
        samples
            .iter()
            .map(|s| outputs(&glam.predict(s, queries).unwrap()))
            .collect()
    };
    let first = pass();
    let before = gpu.stats();
    let second = pass();
    let third = pass();
    assert_eq!(
        made(before, gpu.stats()),
        (0, 0),
        "buffers and bind groups made by two passes over shapes already seen"
    );
    assert!(
        first == second && second == third,
        "reused buffers changed an output"
    );
    for (s, got) in samples.iter().zip(&third) {
        let want = outputs(&cpu.predict(s, queries).unwrap());
        let err = common::rel_err(got, &want, got.len(), None);
        assert!(
            err <= TOL,
            "GPU against CPU: relative error {err:.2e} > {TOL:.0e}"
        );
    }
}

#[test]
fn a_dropped_models_bind_groups_are_let_go() {
    let Some(gpu) = device() else { return };
    let (_, batch) = tiny();
    let cached = || {
        let (mut glam, _) = tiny();
        glam.use_gpu(gpu.clone());
        glam.predict(&batch.samples[0], &batch.query_coords[0])
            .unwrap();
        gpu.stats().bind_groups_cached
    };
    let one = cached();
    // The second model's weights are new buffers, so its bind groups are new; the first model's
    // must have been dropped with its weights, or the cache would hold both.
    let two = cached();
    assert_eq!(
        one, two,
        "bind groups cached after the first model was dropped"
    );
}
