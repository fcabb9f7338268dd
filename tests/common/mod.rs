//! Helpers shared by the integration tests: fixture paths and error measures.
#![allow(dead_code)]

use std::path::PathBuf;

/// The checkout the tests read their fixtures and models from: `GLAM_ROOT` where a test binary
/// runs away from the tree that built it (the GPU bundle, scripts/gpu_bundle.sh).
pub fn root() -> PathBuf {
    std::env::var_os("GLAM_ROOT")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")))
}

pub fn fixtures() -> PathBuf {
    root().join("tests/fixtures")
}

pub fn model_dir(name: &str) -> PathBuf {
    fixtures().join(name)
}

pub fn case(model: &str, case: &str, kind: &str) -> PathBuf {
    fixtures()
        .join("cases")
        .join(format!("{model}.{case}.{kind}.safetensors"))
}

/// `||out - ref|| / ||ref||` in f64, over the rows (of `row` values) where `keep` is true.
pub fn rel_err(out: &[f32], reference: &[f32], row: usize, keep: Option<&[bool]>) -> f64 {
    assert_eq!(
        out.len(),
        reference.len(),
        "compared tensors differ in size"
    );
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for (r, (a, b)) in out.chunks(row).zip(reference.chunks(row)).enumerate() {
        if keep.is_some_and(|k| !k[r]) {
            continue;
        }
        for (&x, &y) in a.iter().zip(b) {
            assert!(x.is_finite(), "non-finite output value {x} in row {r}");
            num += (f64::from(x) - f64::from(y)).powi(2);
            den += f64::from(y).powi(2);
        }
    }
    (num / den.max(f64::MIN_POSITIVE)).sqrt()
}

/// The shipped `models/glam-tiny` and its example input (four held-out samples).
pub fn glam_tiny() -> (glam_engine::model::Glam, glam_engine::model::GlamBatch) {
    let dir = root().join("models/glam-tiny");
    let glam = glam_engine::model::Glam::load(&dir).unwrap();
    let input = dir.join("example.in.safetensors");
    let batch = glam_engine::model::GlamBatch::from_file(&input, &glam.config, None).unwrap();
    (glam, batch)
}

/// A copy of a fixture model directory in a fresh temporary folder, to corrupt in a test.
pub fn scratch_copy(model: &str, tag: &str) -> PathBuf {
    scratch_copy_of(&model_dir(model), &format!("{model}-{tag}"))
}

/// A copy of the model directory `dir` in a fresh temporary folder.
pub fn scratch_copy_of(dir: &std::path::Path, tag: &str) -> PathBuf {
    let dst = std::env::temp_dir().join(format!("glam-test-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dst);
    std::fs::create_dir_all(&dst).unwrap();
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, dst.join(p.file_name().unwrap())).unwrap();
        }
    }
    dst
}

/// erfc by Abramowitz and Stegun 7.1.26 (good to 1.5e-7, for x >= 0).
pub fn erfc(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.3275911 * x);
    let poly = t
        * (0.254829592
            + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
    poly * (-x * x).exp()
}

/// Where there is no GPU adapter: an error where CI requires one (GLAM_REQUIRE_GPU), else a
/// skipped test that says so.
pub fn skip_gpu(e: impl std::fmt::Display) {
    assert!(
        std::env::var_os("GLAM_REQUIRE_GPU").is_none(),
        "GLAM_REQUIRE_GPU is set but there is no GPU adapter: {e}"
    );
    eprintln!("skipped: {e}");
}

/// Rewrites the JSON file at `path` through `edit`.
pub fn edit_json(path: &std::path::Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    edit(&mut json);
    std::fs::write(path, serde_json::to_string_pretty(&json).unwrap()).unwrap();
}
