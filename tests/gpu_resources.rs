//! The GPU's resources: a prediction whose shapes were seen before creates no buffer and no
//! bind group, reused buffers change no output, a dropped model's buffers are let go, and a GPU
//! that fails gives a clear error, or with the fall-back the CPU's result and a record of why.

mod common;

use std::sync::Arc;

use glam_engine::backend::gpu::{Gpu, GpuStats};
use glam_engine::model::{Glam, Prediction, Sample};

/// Relative error of f32 weights on the GPU against the CPU (the parity tests' bound).
const TOL: f64 = 1e-5;

fn device() -> Option<Arc<Gpu>> {
    opened(Gpu::new(true))
}

fn opened(gpu: Result<Gpu, glam_engine::backend::gpu::GpuError>) -> Option<Arc<Gpu>> {
    match gpu {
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
    let (cpu, batch) = common::glam_tiny();
    let (mut glam, _) = common::glam_tiny();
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
fn one_model_on_the_gpu_predicts_from_many_threads_as_from_one() {
    let Some(gpu) = device() else { return };
    let (mut glam, batch) = common::glam_tiny();
    glam.use_gpu(gpu);
    let alone: Vec<Vec<f32>> = batch
        .samples
        .iter()
        .zip(&batch.query_coords)
        .map(|(s, q)| outputs(&glam.predict(s, q).unwrap()))
        .collect();
    let n = batch.samples.len();
    std::thread::scope(|scope| {
        let threads: Vec<_> = (0..4)
            .map(|t| {
                let (glam, batch) = (&glam, &batch);
                // Each thread takes the samples in its own order, twice over.
                scope.spawn(move || {
                    (0..2 * n)
                        .map(|i| (i + t) % n)
                        .map(|i| {
                            let p = glam.predict(&batch.samples[i], &batch.query_coords[i]);
                            (i, outputs(&p.unwrap()))
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        for t in threads {
            for (i, got) in t.join().unwrap() {
                assert!(got == alone[i], "sample {i}: bit for bit as on one thread");
            }
        }
    });
}

#[test]
fn a_dropped_models_bind_groups_are_let_go() {
    let Some(gpu) = device() else { return };
    let (_, batch) = common::glam_tiny();
    let cached = || {
        let (mut glam, _) = common::glam_tiny();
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

/// A device whose storage-binding limit (1 MiB) the context passes and a read of 4096 queries
/// does not: the read fails on the GPU after its context was made there.
fn failing_read() -> Option<(Glam, Glam, Sample, Vec<[i32; 3]>)> {
    let gpu = opened(Gpu::with_max_binding(true, 1 << 20))?;
    let (cpu, batch) = common::glam_tiny();
    let (mut glam, _) = common::glam_tiny();
    glam.use_gpu(gpu);
    let s = batch.samples[0].clone();
    let f = glam.config.f;
    let queries: Vec<[i32; 3]> = (0..f * 4096)
        .map(|i| [(i % 9) as i32 - 4, (i / 9 % 9) as i32 - 4, 0])
        .collect();
    Some((glam, cpu, s, queries))
}

#[test]
fn a_failing_gpu_is_an_error_that_says_why() {
    let Some((glam, _, s, queries)) = failing_read() else {
        return;
    };
    let ctx = glam.context(&s).expect("the context fits the limit");
    let err = glam
        .read(&ctx, &queries)
        .expect_err("the read does not")
        .to_string();
    assert!(err.contains("storage-binding limit"), "{err}");
    assert_eq!(glam.gpu_failure(), None, "no fall-back was asked for");
}

#[test]
fn with_the_fall_back_a_failing_gpu_gives_the_cpus_result_and_is_recorded() {
    let Some((mut glam, cpu, s, queries)) = failing_read() else {
        return;
    };
    glam.fall_back_to_cpu();
    let ctx = glam.context(&s).unwrap();
    let got = glam.read(&ctx, &queries).unwrap();
    let want = cpu.predict(&s, &queries).unwrap();
    assert_eq!(
        outputs(&got),
        outputs(&want),
        "the CPU's result, bit for bit"
    );
    let why = glam.gpu_failure().expect("the failure is recorded");
    assert!(why.contains("storage-binding limit"), "{why}");
    // Later calls go to the CPU at once, contexts included.
    let again = glam.predict(&s, &queries).unwrap();
    assert_eq!(outputs(&again), outputs(&want));
}
