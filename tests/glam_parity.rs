//! GLaM on the CPU and on the GPU against the PyTorch reference of python/glam_ref (fixtures of
//! scripts/make_glam_fixtures.py): every output tensor and score, both backbone families.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam_engine::backend::cpu::Precision;
use glam_engine::model::{Glam, GlamBatch, GlamOutput};
use glam_engine::tensor::{read_tensors, FileTensor};
use glam_engine::tokens::select_tokens;

const TOL: f64 = 1e-5;
/// The trained model: its weights are no longer small random draws, so outputs are larger and
/// sums longer; the bound the training issue asks for.
const TOL_TRAINED: f64 = 1e-4;
/// With f16 weight storage (the GPU default where the adapter has it), per tensor and score.
const TOL_F16: f64 = 5e-3;
/// The CPU at `Precision::Bf16` may differ from the f32 reference by at most this many times the
/// reference's own bf16 forward does (the bound of the precision issue).
const BF16_PATH_FACTOR: f64 = 1.5;

/// Where the model runs: the CPU, or the GPU with f32 weights or with its default storage.
#[derive(Clone, Copy, PartialEq)]
enum Where {
    Cpu,
    GpuF32,
    GpuDefault,
}

fn glam_case(name: &str) -> PathBuf {
    common::fixtures().join("glam_cases").join(name)
}

fn check(model: &str, on: Where) {
    check_files(
        model,
        &common::model_dir(model),
        &glam_case(&format!("{model}.batch.in.safetensors")),
        &glam_case(&format!("{model}.batch.ref.safetensors")),
        TOL,
        on,
    );
}

const PREDICTIONS: [&str; 3] = ["future_map", "waypoint_latents", "waypoints"];

/// `glam`'s predictions and scores on the batch of `input`, as `glam predict` writes them.
fn outputs(glam: &Glam, model: &str, input: &Path) -> BTreeMap<String, FileTensor> {
    let batch = GlamBatch::from_file(input, &glam.config, None).unwrap();
    let preds = glam
        .predict_batch(&batch.samples, &batch.query_coords)
        .unwrap();
    let targets = batch.targets.as_ref().expect("the case has targets");
    let scores = preds
        .iter()
        .zip(targets)
        .map(|(p, t)| glam.score(p, t).unwrap())
        .collect();
    let out = GlamOutput::new(&glam.config, &preds, Some(scores));
    let path = std::env::temp_dir().join(format!(
        "glam-parity-{}-{model}-{}.safetensors",
        std::process::id(),
        glam.precision().name()
    ));
    out.write(&path).unwrap();
    read_tensors(&path).unwrap()
}

fn prediction_error(
    model: &str,
    name: &str,
    got: &BTreeMap<String, FileTensor>,
    want: &BTreeMap<String, FileTensor>,
) -> f64 {
    let (g, w) = (got[name].to_f32().unwrap(), want[name].to_f32().unwrap());
    assert_eq!(g.shape, w.shape, "{model}: {name} shape");
    common::rel_err(&g.data, &w.data, *g.shape.last().unwrap(), None)
}

/// With bf16 products on the CPU, each prediction within `BF16_PATH_FACTOR` times the
/// reference's own bf16 error (recorded by scripts/make_glam_fixtures.py next to the case).
fn check_bf16(model: &str) {
    let mut glam = Glam::load(&common::model_dir(model)).unwrap_or_else(|e| panic!("{model}: {e}"));
    glam.set_precision(Precision::Bf16);
    let got = outputs(
        &glam,
        model,
        &glam_case(&format!("{model}.batch.in.safetensors")),
    );
    let want = read_tensors(&glam_case(&format!("{model}.batch.ref.safetensors"))).unwrap();
    let path = glam_case(&format!("{model}.batch.bf16.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let torch: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut report = vec![];
    for name in PREDICTIONS {
        let err = prediction_error(model, name, &got, &want);
        let bound = BF16_PATH_FACTOR
            * torch["rel_err"][name]
                .as_f64()
                .unwrap_or_else(|| panic!("{}: no rel_err.{name}", path.display()));
        report.push(format!("{name} {err:.2e} (bound {bound:.2e})"));
        assert!(
            err <= bound,
            "{model} (bf16 products): {name} rel err {err:.2e} > {bound:.2e}"
        );
    }
    println!("{model} (bf16 products): {}", report.join(", "));
}

/// The model of `dir` on `input` against the reference outputs and scores in `reference`.
fn check_files(model: &str, dir: &Path, input: &Path, reference: &Path, tol: f64, on: Where) {
    let mut glam = Glam::load(dir).unwrap_or_else(|e| panic!("{model}: {e}"));
    let mut tol = tol;
    if on != Where::Cpu {
        match glam_engine::backend::gpu::Gpu::new(true) {
            Ok(mut g) => {
                if on == Where::GpuF32 {
                    g.set_f16_weights(false);
                } else if g.f16_weights() {
                    tol = TOL_F16;
                }
                glam.use_gpu(std::sync::Arc::new(g))
            }
            Err(e) => return common::skip_gpu(e),
        }
    }
    let got = outputs(&glam, model, input);
    let want = read_tensors(reference).unwrap();
    let mut report = vec![];
    for name in PREDICTIONS {
        let err = prediction_error(model, name, &got, &want);
        report.push(format!("{name} {err:.2e}"));
        assert!(err <= tol, "{model}: {name} rel err {err:.2e} > {tol:e}");
    }
    for name in [
        "loss_map",
        "loss_waypoint",
        "loss",
        "translation_error_m",
        "heading_error_deg",
    ] {
        let (g, w) = (
            got[name].to_f32().unwrap().data,
            want[name].to_f32().unwrap().data,
        );
        let mut worst = 0.0f64;
        for (b, (x, y)) in g.iter().zip(&w).enumerate() {
            assert_eq!(
                x.is_nan(),
                y.is_nan(),
                "{model}: {name}[{b}] = {x}, reference {y}"
            );
            if !y.is_nan() {
                let err = f64::from((x - y).abs()) / f64::from(y.abs()).max(1e-12);
                worst = worst.max(err);
                assert!(
                    err <= tol,
                    "{model}: {name}[{b}] = {x}, reference {y} (rel err {err:.2e})"
                );
            }
        }
        report.push(format!("{name} {worst:.2e}"));
    }
    for name in ["has_map_target", "has_waypoint_target"] {
        assert_eq!(
            got[name].to_i64().unwrap().data,
            want[name].to_i64().unwrap().data,
            "{model}: {name}"
        );
    }
    println!("{model} (tolerance {tol:e}): {}", report.join(", "));
}

#[test]
fn glam_on_qwen3_5_matches_the_reference() {
    check("glam-qwen3_5", Where::Cpu);
}

#[test]
fn glam_on_qwen3_matches_the_reference() {
    check("glam-qwen3", Where::Cpu);
}

/// Version 2's map tokens: cells of every level and both kinds, coordinates across 50 m.
#[test]
fn glam_with_multi_resolution_map_tokens_matches_the_reference() {
    check("glam-qwen3_5-v2", Where::Cpu);
}

#[test]
fn glam_with_multi_resolution_map_tokens_matches_the_reference_on_the_gpu() {
    check("glam-qwen3_5-v2", Where::GpuF32);
}

#[test]
fn glam_on_qwen3_5_with_bf16_products_within_the_references_bf16_error() {
    check_bf16("glam-qwen3_5");
}

#[test]
fn glam_on_qwen3_with_bf16_products_within_the_references_bf16_error() {
    check_bf16("glam-qwen3");
}

#[test]
fn glam_on_qwen3_5_matches_the_reference_on_the_gpu() {
    check("glam-qwen3_5", Where::GpuF32);
}

#[test]
fn glam_on_qwen3_matches_the_reference_on_the_gpu() {
    check("glam-qwen3", Where::GpuF32);
}

#[test]
fn glam_with_the_gpus_default_f16_weights_matches_the_reference_within_f16_rounding() {
    check("glam-qwen3_5", Where::GpuDefault);
    check("glam-qwen3", Where::GpuDefault);
}

/// Every trained model shipped under models/ (those with held-out examples: glam-tiny and the
/// larger ones) on held-out val samples, against the outputs of the PyTorch model it was
/// exported from (scripts/train_glam.py writes both files).
#[test]
fn the_shipped_trained_models_match_their_pytorch_outputs() {
    let models = common::root().join("models");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&models)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|d| d.join("example.ref.safetensors").exists())
        .collect();
    dirs.sort();
    assert!(dirs.iter().any(|d| d.ends_with("glam-tiny")), "{dirs:?}");
    for dir in dirs {
        let name = dir.file_name().unwrap().to_string_lossy().to_string();
        let (input, reference) = (
            dir.join("example.in.safetensors"),
            dir.join("example.ref.safetensors"),
        );
        for on in [Where::Cpu, Where::GpuF32] {
            check_files(&name, &dir, &input, &reference, TOL_TRAINED, on);
        }
    }
}

#[test]
fn token_selection_matches_the_reference() {
    let t = read_tensors(&glam_case("select_tokens.safetensors")).unwrap();
    let coords: Vec<[i32; 3]> = t["coords"]
        .to_i64()
        .unwrap()
        .data
        .chunks(3)
        .map(|c| [c[0] as i32, c[1] as i32, c[2] as i32])
        .collect();
    let valid: Vec<bool> = t["valid"]
        .to_i64()
        .unwrap()
        .data
        .iter()
        .map(|&v| v == 1)
        .collect();
    let as_usize = |name: &str| {
        t[name]
            .to_i64()
            .unwrap()
            .data
            .iter()
            .map(|&v| v as usize)
            .collect::<Vec<_>>()
    };
    assert_eq!(select_tokens(&coords, &valid, None), as_usize("order"));
    assert_eq!(
        select_tokens(&coords, &valid, Some(10)),
        as_usize("order_limit")
    );
}

#[test]
fn goal_text_tokenizes_as_the_reference() {
    let path = glam_case("tokenizer.safetensors");
    let bytes = std::fs::read(&path).unwrap();
    let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let phrases = meta.metadata().clone().expect("phrases in the metadata");
    let t = read_tensors(&path).unwrap();
    let glam = Glam::load(&common::root().join("models/glam-tiny")).unwrap();
    let mut n = 0;
    for (key, phrase) in phrases.iter().filter(|(k, _)| k.starts_with("phrase.")) {
        let want = t[&format!("ids.{}", &key["phrase.".len()..])]
            .to_i64()
            .unwrap()
            .data;
        assert_eq!(glam.tokenize(phrase).unwrap(), want, "{phrase:?}");
        n += 1;
    }
    assert!(n >= 3, "the fixture holds {n} phrases");
}
