//! The vision-language encoders (SigLIP, CLIP) against `transformers` on the tiny random
//! checkpoints of scripts/make_encoder_fixtures.py, on the CPU and on the GPU with f32 weights:
//! every layer's hidden state (the first that differs is named), the image and text embeddings,
//! the dense patch features, and texts through tokenizer.json. Bad checkpoints are errors that
//! name the file and the tensor or field.

mod common;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

use common::{edit_json, scratch_copy_of};
use glam_engine::backend::gpu::Gpu;
use glam_engine::backend::Backend;
use glam_engine::model::Encoder;
use glam_engine::tensor::{read_tensors, FileTensor};

/// The largest difference allowed from transformers' f32 outputs.
const TOL: f32 = 1e-4;

fn fixture(name: &str) -> PathBuf {
    common::fixtures().join("encoder").join(name)
}

fn max_diff(got: &[f32], want: &[f32]) -> f32 {
    assert_eq!(got.len(), want.len(), "sizes differ");
    got.iter()
        .zip(want)
        .map(|(a, b)| {
            if a.is_finite() {
                (a - b).abs()
            } else {
                f32::INFINITY
            }
        })
        .fold(0.0, f32::max)
}

fn f32s(t: &BTreeMap<String, FileTensor>, name: &str) -> Vec<f32> {
    t[name].to_f32().unwrap().data
}

/// Each tensor in `pairs` within TOL, in order, so that the first failure is the earliest
/// layer that differs.
fn compare(what: &str, pairs: &[(String, &[f32], Vec<f32>)]) {
    for (name, got, want) in pairs {
        let d = max_diff(got, want);
        assert!(
            d <= TOL,
            "{what}: {name} is the first to differ: max |diff| {d:.3e} > {TOL:e}"
        );
    }
}

fn check(name: &str, gpu: bool) {
    let cpu = Encoder::load(&fixture(name)).unwrap();
    if !gpu {
        return check_on(name, "CPU", &cpu);
    }
    match Gpu::new(true) {
        Ok(mut g) => {
            g.set_f16_weights(false);
            check_on(name, "GPU", &cpu.on(Arc::new(g)))
        }
        Err(e) => common::skip_gpu(e),
    }
}

fn check_on<B: Backend>(name: &str, on: &str, enc: &Encoder<B>) {
    let what = format!("{name} on the {on}");
    let t = read_tensors(&fixture(name).join("cases.safetensors")).unwrap();

    let px = t["pixel_values"].to_f32().unwrap();
    let images = px.shape[0];
    let out = enc.encode_pixels(&px.data, images, true).unwrap();
    let mut pairs: Vec<(String, &[f32], Vec<f32>)> = out
        .hidden_states
        .iter()
        .enumerate()
        .map(|(k, h)| {
            let key = format!("vision.hidden_states.{k}");
            (key.clone(), h.as_slice(), f32s(&t, &key))
        })
        .collect();
    assert!(t.contains_key(&format!("vision.hidden_states.{}", pairs.len() - 1)));
    assert!(!t.contains_key(&format!("vision.hidden_states.{}", pairs.len())));
    pairs.push(("image_embeds".into(), &out.embeds, f32s(&t, "image_embeds")));
    pairs.push((
        "patch_features".into(),
        &out.patches,
        f32s(&t, "patch_features"),
    ));
    compare(&what, &pairs);

    // Colour images through the engine's preprocessing (the same size, and a wider view that
    // is resized), against PyTorch's interpolation and transformers' towers.
    let (mut embeds, mut patches) = (Vec::new(), Vec::new());
    for key in ["rgb", "rgb_wide"] {
        let (shape, bytes) = (&t[key].shape, t[key].bytes());
        let views: Vec<&[u8]> = bytes.chunks_exact(shape[1] * shape[2] * 3).collect();
        let out = enc.encode_rgb(&views, shape[1], shape[2]).unwrap();
        embeds.extend(out.embeds);
        patches.extend(out.patches);
    }
    compare(
        &what,
        &[
            (
                "rgb_image_embeds".into(),
                &embeds,
                f32s(&t, "rgb_image_embeds"),
            ),
            (
                "rgb_patch_features".into(),
                &patches,
                f32s(&t, "rgb_patch_features"),
            ),
        ],
    );

    let ids = t["input_ids"].to_i64().unwrap();
    let text = enc.encode_ids(&ids.data, ids.shape[0], true).unwrap();
    let mut pairs: Vec<(String, &[f32], Vec<f32>)> = text
        .hidden_states
        .iter()
        .enumerate()
        .map(|(k, h)| {
            let key = format!("text.hidden_states.{k}");
            (key.clone(), h.as_slice(), f32s(&t, &key))
        })
        .collect();
    assert!(!t.contains_key(&format!("text.hidden_states.{}", pairs.len())));
    pairs.push(("text_embeds".into(), &text.embeds, f32s(&t, "text_embeds")));
    compare(&what, &pairs);

    let texts: Vec<String> =
        serde_json::from_str(&std::fs::read_to_string(fixture(name).join("texts.json")).unwrap())
            .unwrap();
    let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
    let got = enc.encode_text(&refs).unwrap();
    compare(
        &what,
        &[(
            "text_embeds_tokenized".into(),
            &got,
            f32s(&t, "text_embeds_tokenized"),
        )],
    );
}

#[test]
fn siglip_matches_transformers_on_the_cpu() {
    check("siglip", false);
}

#[test]
fn siglip_matches_transformers_on_the_gpu() {
    check("siglip", true);
}

#[test]
fn clip_matches_transformers_on_the_cpu() {
    check("clip", false);
}

#[test]
fn clip_matches_transformers_on_the_gpu() {
    check("clip", true);
}

fn load_err(dir: &std::path::Path) -> String {
    match Encoder::load(dir) {
        Ok(_) => panic!("{} loaded, expected an error", dir.display()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_missing_tensor_is_named() {
    let dir = scratch_copy_of(&fixture("siglip"), "encoder-missing");
    // One layer more than the checkpoint holds.
    edit_json(&dir.join("config.json"), |j| {
        j["vision_config"]["num_hidden_layers"] = 4.into()
    });
    let msg = load_err(&dir);
    assert!(
        msg.contains("model.safetensors")
            && msg.contains("vision_model.encoder.layers.3.")
            && msg.contains("is missing"),
        "{msg}"
    );
}

#[test]
fn a_wrong_shape_names_the_tensor_and_both_shapes() {
    let dir = scratch_copy_of(&fixture("clip"), "encoder-shape");
    edit_json(&dir.join("config.json"), |j| {
        j["projection_dim"] = 41.into()
    });
    let msg = load_err(&dir);
    assert!(
        msg.contains("visual_projection.weight")
            && msg.contains("[41, 64]")
            && msg.contains("[40, 64]"),
        "{msg}"
    );
}

#[test]
fn an_unknown_family_is_named() {
    let dir = scratch_copy_of(&fixture("clip"), "encoder-family");
    edit_json(&dir.join("config.json"), |j| {
        j["model_type"] = "bert".into()
    });
    let msg = load_err(&dir);
    assert!(
        msg.contains("config.json")
            && msg.contains("unknown model_type 'bert'")
            && msg.contains("siglip or clip"),
        "{msg}"
    );
    edit_json(&dir.join("config.json"), |j| {
        j["model_type"] = "siglip2".into()
    });
    let msg = load_err(&dir);
    assert!(
        msg.contains("model_type") && msg.contains("NaFlex"),
        "{msg}"
    );
}

#[test]
fn an_unsupported_activation_is_named() {
    let dir = scratch_copy_of(&fixture("siglip"), "encoder-act");
    edit_json(&dir.join("config.json"), |j| {
        j["text_config"]["hidden_act"] = "relu".into()
    });
    let msg = load_err(&dir);
    assert!(
        msg.contains("text_config.hidden_act") && msg.contains("'relu'"),
        "{msg}"
    );
}

#[test]
fn bad_inputs_are_errors() {
    let enc = Encoder::load(&fixture("clip")).unwrap();
    let msg = enc
        .encode_pixels(&[0.0; 10], 1, false)
        .err()
        .unwrap()
        .to_string();
    assert!(
        msg.contains("pixel_values") && msg.contains("1 images x 3 x 40 x 40"),
        "{msg}"
    );
    let msg = enc
        .encode_ids(&[1, 99, 3], 1, false)
        .err()
        .unwrap()
        .to_string();
    assert!(msg.contains("input_ids") && msg.contains("id 99"), "{msg}");
    // CLIP pools at the end-of-text token: a text without it cannot be pooled.
    let msg = enc
        .encode_ids(&[1, 5, 6], 1, false)
        .err()
        .unwrap()
        .to_string();
    assert!(msg.contains("end-of-text token 3"), "{msg}");
    let long = vec!["a"; 20].join(" ");
    let msg = enc.encode_text(&[&long]).err().unwrap().to_string();
    assert!(
        msg.contains("text[0]") && msg.contains("22 tokens"),
        "{msg}"
    );
}

/// A closed form of the dense recipe: where an image is one patch, the pooling head's softmax
/// has one key, so SigLIP's patch feature is the image embedding itself.
#[test]
fn a_one_patch_siglip_image_has_its_embedding_as_its_patch_feature() {
    let json = serde_json::json!({
        "model_type": "siglip",
        "vision_config": {"hidden_size": 32, "intermediate_size": 40, "num_hidden_layers": 2,
                          "num_attention_heads": 4, "image_size": 8, "patch_size": 8},
        "text_config": {"hidden_size": 32, "intermediate_size": 40, "num_hidden_layers": 1,
                        "num_attention_heads": 4, "vocab_size": 10, "max_position_embeddings": 4},
    });
    let config =
        glam_engine::model::EncoderConfig::from_json(&json, std::path::Path::new("inline"))
            .unwrap();
    let enc = Encoder::random(config, 3, glam_engine::tensor::WeightDtype::F32).unwrap();
    let pixels = glam_engine::tensor::random::uniform(4, "px", 2 * 3 * 8 * 8, 1.0);
    let out = enc.encode_pixels(&pixels, 2, false).unwrap();
    let d = max_diff(&out.patches, &out.embeds);
    assert!(d <= 1e-5, "patch feature vs embedding: max |diff| {d:.3e}");
    assert!(
        out.embeds.iter().any(|&x| x.abs() > 1e-3),
        "a trivial embedding"
    );
}
