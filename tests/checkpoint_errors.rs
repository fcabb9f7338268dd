//! Bad checkpoints, configs and inputs give errors that name the file, tensor or field and the
//! expected and found values, never a panic.

mod common;

use std::fs;

use common::{case, model_dir, scratch_copy};
use glam_engine::model::{Backbone, BackboneInput, ModelError};
use glam_engine::tensor::{IntTensor, OutTensor};

fn load_err(dir: &std::path::Path) -> String {
    match Backbone::load(dir) {
        Ok(_) => panic!("{} loaded, expected an error", dir.display()),
        Err(e) => e.to_string(),
    }
}

fn edit_config(dir: &std::path::Path, edit: impl FnOnce(&mut serde_json::Value)) {
    common::edit_json(&dir.join("config.json"), edit);
}

#[test]
fn truncated_file_is_an_error_naming_it() {
    let dir = scratch_copy("qwen3_5-text-bf16", "truncated");
    let file = dir.join("model.safetensors");
    let bytes = fs::read(&file).unwrap();
    fs::write(&file, &bytes[..bytes.len() - 100]).unwrap();
    let msg = load_err(&dir);
    assert!(
        msg.contains("model.safetensors") && msg.contains("truncated or corrupt"),
        "{msg}"
    );
}

#[test]
fn garbage_header_is_an_error() {
    let dir = scratch_copy("qwen3_5-text-bf16", "garbage");
    fs::write(
        dir.join("model.safetensors"),
        b"\xff\xff\xff\xff\xff\xff\xff\x7fnot a header",
    )
    .unwrap();
    let msg = load_err(&dir);
    assert!(
        msg.contains("model.safetensors") && msg.contains("not a valid safetensors file"),
        "{msg}"
    );
}

#[test]
fn wrong_shape_names_tensor_expected_and_found() {
    let dir = scratch_copy("qwen3_5-text-bf16", "shape");
    // One more intermediate unit in the config than the checkpoint has.
    edit_config(&dir, |j| j["intermediate_size"] = 81.into());
    let msg = load_err(&dir);
    assert!(msg.contains("model.layers.0.mlp.gate_proj.weight"), "{msg}");
    assert!(
        msg.contains("[80, 64]") && msg.contains("[81, 64]"),
        "{msg}"
    );
    assert!(msg.contains("model.safetensors"), "{msg}");
}

#[test]
fn a_nan_weight_names_the_tensor_and_index() {
    let dir = scratch_copy("qwen3_5-text-bf16", "nan");
    let file = dir.join("model.safetensors");
    let bytes = fs::read(&file).unwrap();
    let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let name = "model.layers.1.mlp.up_proj.weight";
    let info = meta.info(name).unwrap();
    assert_eq!(info.dtype, safetensors::Dtype::BF16);
    // Element 7 of that tensor becomes a bf16 NaN (0x7fc0).
    let at = 8 + meta_len(&bytes) + info.data_offsets.0 + 7 * 2;
    let mut bytes = bytes.clone();
    bytes[at..at + 2].copy_from_slice(&0x7fc0u16.to_le_bytes());
    fs::write(&file, &bytes).unwrap();
    let msg = load_err(&dir);
    assert!(
        msg.contains(name) && msg.contains("non-finite value NaN at flat index 7"),
        "{msg}"
    );
    assert!(msg.contains("model.safetensors"), "{msg}");
}

fn meta_len(bytes: &[u8]) -> usize {
    u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize
}

#[test]
fn missing_tensor_names_it() {
    let dir = scratch_copy("qwen3_5-text-bf16", "missing");
    edit_config(&dir, |j| {
        j["num_hidden_layers"] = 5.into();
        j["layer_types"]
            .as_array_mut()
            .unwrap()
            .push("linear_attention".into());
    });
    let msg = load_err(&dir);
    assert!(
        msg.contains("model.layers.4.") && msg.contains("is missing"),
        "{msg}"
    );
}

#[test]
fn missing_shard_is_an_error() {
    let dir = scratch_copy("qwen3-tiny", "shard");
    fs::remove_file(dir.join("model-00002-of-00003.safetensors")).unwrap();
    let msg = load_err(&dir);
    assert!(msg.contains("model-00002-of-00003.safetensors"), "{msg}");
}

#[test]
fn unknown_model_type_names_it() {
    let dir = scratch_copy("qwen3-tiny", "type");
    edit_config(&dir, |j| j["model_type"] = "llama".into());
    let msg = load_err(&dir);
    assert!(
        msg.contains("config.json") && msg.contains("unknown model_type 'llama'"),
        "{msg}"
    );
}

#[test]
fn missing_config_field_names_it() {
    let dir = scratch_copy("qwen3_5-tiny", "field");
    edit_config(&dir, |j| {
        j["text_config"]
            .as_object_mut()
            .unwrap()
            .remove("linear_key_head_dim");
    });
    let msg = load_err(&dir);
    assert!(
        msg.contains("config.json")
            && msg.contains("text_config.linear_key_head_dim")
            && msg.contains("missing"),
        "{msg}"
    );
}

#[test]
fn unsupported_setting_fails_at_load() {
    let dir = scratch_copy("qwen3-tiny", "act");
    edit_config(&dir, |j| j["hidden_act"] = "gelu".into());
    let msg = load_err(&dir);
    assert!(msg.contains("hidden_act") && msg.contains("gelu"), "{msg}");
}

#[test]
fn bad_inputs_name_the_input() {
    let model = Backbone::load(&model_dir("qwen3-tiny")).unwrap();
    let vocab = model.config.vocab_size as i64;
    let err = |input: BackboneInput| match model.forward(&input, false, false) {
        Err(ModelError::Input { name, reason }) => format!("{name}: {reason}"),
        other => panic!("expected an input error, got {other:?}"),
    };
    let ids = IntTensor::new(&[1, 3], vec![1, vocab, 2]);
    assert!(err(BackboneInput::ids(ids)).starts_with("input_ids: id 160 at [0, 1]"));

    let mut input = BackboneInput::ids(IntTensor::new(&[1, 3], vec![1, 2, 3]));
    input.attention_mask = Some(IntTensor::new(&[1, 2], vec![1, 1]));
    assert!(err(input.clone()).contains("attention_mask: expected shape [1, 3], found [1, 2]"));
    input.attention_mask = Some(IntTensor::new(&[1, 3], vec![1, 2, 1]));
    assert!(err(input.clone()).contains("values must be 0 or 1"));

    input.attention_mask = None;
    input.position_ids = Some(IntTensor::new(&[3, 1, 3], vec![0, 1, 2, 0, 0, 0, 0, 1, 2]));
    assert!(err(input).contains("position_ids: three different rows"));

    let empty = BackboneInput::ids(IntTensor::new(&[1, 0], vec![]));
    assert!(err(empty).contains("empty batch"));

    let max = model.config.max_position_embeddings.unwrap();
    let long = BackboneInput::ids(IntTensor::new(&[1, max + 1], vec![1; max + 1]));
    let msg = err(long);
    assert!(
        msg.contains(&format!(
            "T = {} tokens, more than the model's max_position_embeddings {max}",
            max + 1
        )),
        "{msg}"
    );
}

#[test]
fn a_tokenizer_pads_and_truncates_only_when_asked_as_transformers_does() {
    let tiny = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/glam-tiny");
    let dir = common::scratch_copy_of(&tiny, "tokenizer");
    let goal = "find the chair in the kitchen";
    let plain = glam_engine::model::Glam::load(&dir)
        .unwrap()
        .tokenize(goal)
        .unwrap();
    assert!(plain.len() > 1, "{plain:?}");
    // A file that asks to pad every encoding to 10^10 ids and to cut it to one.
    let path = dir.join("tokenizer.json");
    let mut json: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&path).unwrap()).unwrap();
    json["padding"] = serde_json::json!({
        "strategy": {"Fixed": 10_000_000_000u64}, "direction": "Right", "pad_to_multiple_of": null,
        "pad_id": 0, "pad_type_id": 0, "pad_token": "<pad>"
    });
    json["truncation"] = serde_json::json!({
        "direction": "Right", "max_length": 1, "strategy": "LongestFirst", "stride": 0
    });
    fs::write(&path, serde_json::to_string(&json).unwrap()).unwrap();
    let glam = glam_engine::model::Glam::load(&dir).unwrap();
    assert_eq!(glam.tokenize(goal).unwrap(), plain);
}

#[test]
fn input_file_with_unknown_tensor_is_an_error() {
    let path = std::env::temp_dir().join(format!(
        "glam-test-{}-extra.safetensors",
        std::process::id()
    ));
    let ids = glam_engine::tensor::Tensor::new(&[1, 2], vec![1.0, 2.0]);
    glam_engine::tensor::write_tensors(
        &path,
        &[
            ("input_ids".into(), OutTensor::F32(&ids)),
            ("labels".into(), OutTensor::F32(&ids)),
        ],
    )
    .unwrap();
    let msg = BackboneInput::from_file(&path).unwrap_err().to_string();
    assert!(
        msg.contains("labels") && msg.contains("unexpected tensor"),
        "{msg}"
    );
    // f32 ids are refused by dtype, naming the tensor.
    glam_engine::tensor::write_tensors(&path, &[("input_ids".into(), OutTensor::F32(&ids))])
        .unwrap();
    let msg = BackboneInput::from_file(&path).unwrap_err().to_string();
    assert!(
        msg.contains("input_ids") && msg.contains("dtype F32"),
        "{msg}"
    );
    assert!(BackboneInput::from_file(&case("qwen3-tiny", "ids", "in")).is_ok());
}

#[test]
fn f16_and_mixed_dtype_files_load_exactly() {
    use half::{bf16, f16};
    use safetensors::{tensor::TensorView, Dtype};
    // Values exactly representable in both half formats.
    let vals = [0.5f32, -1.25, 3.0, 0.0, -0.375, 1024.0];
    let f16s: Vec<u8> = vals
        .iter()
        .flat_map(|&v| f16::from_f32(v).to_le_bytes())
        .collect();
    let bf16s: Vec<u8> = vals
        .iter()
        .flat_map(|&v| bf16::from_f32(v).to_le_bytes())
        .collect();
    let f32s: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    let path = std::env::temp_dir().join(format!(
        "glam-test-{}-dtypes.safetensors",
        std::process::id()
    ));
    let views = vec![
        ("a", TensorView::new(Dtype::F16, vec![2, 3], &f16s).unwrap()),
        (
            "b",
            TensorView::new(Dtype::BF16, vec![3, 2], &bf16s).unwrap(),
        ),
        ("c", TensorView::new(Dtype::F32, vec![6], &f32s).unwrap()),
    ];
    safetensors::serialize_to_file(views, None, &path).unwrap();
    let ckpt = glam_engine::tensor::Checkpoint::open_file(&path).unwrap();
    for (name, dtype, bytes) in [
        ("a", glam_engine::tensor::WeightDtype::F16, 12),
        ("b", glam_engine::tensor::WeightDtype::BF16, 12),
        ("c", glam_engine::tensor::WeightDtype::F32, 24),
    ] {
        let w = ckpt.get(name).unwrap();
        assert_eq!(
            (w.dtype, w.nbytes()),
            (dtype, bytes),
            "{name} keeps its dtype and size in memory"
        );
        assert_eq!(w.to_f32(), vals, "{name}");
    }
}

#[test]
fn glam_json_sizes_and_scales_are_checked_with_the_field_named() {
    let src =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/glam-tiny/glam.json");
    let base: serde_json::Value = serde_json::from_str(&fs::read_to_string(src).unwrap()).unwrap();
    let path = std::env::temp_dir().join(format!("glam-test-{}-glam.json", std::process::id()));
    let err = |edit: serde_json::Value| {
        let mut j = base.clone();
        for (k, v) in edit.as_object().unwrap() {
            j[k] = v.clone();
        }
        fs::write(&path, j.to_string()).unwrap();
        glam_engine::model::GlamConfig::from_file(&path)
            .unwrap_err()
            .to_string()
    };
    let cases = [
        (
            serde_json::json!({"q": 1_000_000_000_000u64}),
            "q",
            "positive integer up to 1048576",
        ),
        (
            serde_json::json!({"h": 1024, "n": 1 << 20}),
            "h * n * d_f",
            "34359738368 values per sample",
        ),
        (
            serde_json::json!({"f": 1 << 20, "q": 1 << 10}),
            "f * q * d_f",
            "values per sample",
        ),
        (
            serde_json::json!({"token_size": 0.0}),
            "token_size",
            "positive number, found 0",
        ),
        (
            serde_json::json!({"lambda_w": -1.0}),
            "lambda_w",
            "0 or above, found -1",
        ),
    ];
    for (edit, field, says) in cases {
        let msg = err(edit);
        assert!(msg.contains(field) && msg.contains(says), "{msg}");
    }
}

#[test]
fn a_glam_json_of_the_older_name_voxel_size_reads_as_the_token_size() {
    let src =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/glam-tiny/glam.json");
    let mut old: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&src).unwrap()).unwrap();
    let map = old.as_object_mut().unwrap();
    let size = map
        .remove("token_size")
        .expect("the shipped glam.json names token_size");
    map.insert("voxel_size".into(), serde_json::json!(0.2));
    let path = std::env::temp_dir().join(format!("glam-test-{}-old.json", std::process::id()));
    fs::write(&path, old.to_string()).unwrap();
    let read = glam_engine::model::GlamConfig::from_file(&path).unwrap();
    let shipped = glam_engine::model::GlamConfig::from_file(&src).unwrap();
    assert_eq!(read.token_size, 0.2);
    assert_eq!(shipped.token_size, size.as_f64().unwrap() as f32);
    let _ = fs::remove_file(path);
}
