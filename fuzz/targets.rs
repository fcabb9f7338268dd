//! The fuzz targets: every parser of data from outside, each fed one file's bytes through the
//! engine's own entry point. Shared by the fuzzer (`fuzz/main.rs`) and the regression tests
//! (`tests/fuzz_regressions.rs`), which replay `fuzz/regressions/<target>/*`.

use std::path::{Path, PathBuf};

use glam_engine::data::{samples, QuerySampling, Recording, Reveal, SliceConfig};
use glam_engine::memory::Memory;
use glam_engine::model::{Encoder, Glam, GlamBatch, GlamConfig};
use glam_engine::nav::{Revealed, QUERY_RADIUS};
use glam_engine::sim::EpisodeSet;
use glam_engine::tokens::lod::HistoryLayout;
use glam_engine::tokens::{map_tokens, TokenHistory, TokenPolicy};

/// One target: its name, the file it writes the input to (under a scratch folder), and the
/// parser it calls on that file.
pub struct Target {
    pub name: &'static str,
    pub file: &'static str,
    pub run: fn(&Path) -> Result<(), String>,
    /// Mends what a checksum would reject (so that mutations reach the parser behind it).
    pub mend: Option<fn(&mut [u8])>,
}

/// A memory file ends in the CRC-32 of everything before it.
fn mend_crc(b: &mut [u8]) {
    if b.len() >= 16 {
        let n = b.len() - 4;
        let crc = crc32fast::hash(&b[..n]);
        b[n..].copy_from_slice(&crc.to_le_bytes());
    }
}

/// No single allocation may exceed this: every input here is well under 8 MB.
pub const ALLOC_LIMIT: usize = 1 << 30;

/// The system allocator, aborting with a backtrace on an allocation beyond [`ALLOC_LIMIT`]
/// (the engine must check sizes taken from a file against the file before allocating).
pub struct Guarded;

unsafe impl std::alloc::GlobalAlloc for Guarded {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        if layout.size() > ALLOC_LIMIT {
            eprintln!(
                "finding: an allocation of {} bytes, at\n{}",
                layout.size(),
                std::backtrace::Backtrace::force_capture()
            );
            std::process::abort();
        }
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A model file of a scratch copy of models/glam-tiny, loaded whole (config.json, glam.json,
/// tokenizer.json and both safetensors files pass through their parsers and shape checks).
fn model_file(file: &Path) -> Result<(), String> {
    let dir = file.parent().expect("the scratch model folder");
    Glam::load(dir).map(|_| ()).map_err(|e| e.to_string())
}

/// A file of a scratch copy of the tiny SigLIP of tests/fixtures/encoder (with a
/// preprocessor_config.json), loaded whole and run on a text and a small image.
fn encoder_file(file: &Path) -> Result<(), String> {
    let dir = file.parent().expect("the scratch encoder folder");
    let enc = Encoder::load(dir).map_err(|e| e.to_string())?;
    enc.encode_text(&["a chair"]).map_err(|e| e.to_string())?;
    enc.encode_rgb(&[&[128u8; 6 * 5 * 3]], 6, 5)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

/// tokenizer.json, loaded with the model and then used on a goal.
fn tokenizer(file: &Path) -> Result<(), String> {
    let dir = file.parent().expect("the scratch model folder");
    let glam = Glam::load(dir).map_err(|e| e.to_string())?;
    glam.tokenize("find the chair in the kitchen")
        .map(|_| ())
        .map_err(|e| e.to_string())
}

/// A recording, read and sliced into samples (a small slicing, so that the three-step seed
/// gives one).
fn recording(file: &Path) -> Result<(), String> {
    let rec = Recording::read(file).map_err(|e| e.to_string())?;
    let cfg = SliceConfig {
        h: 2,
        n: 8,
        f: 1,
        q: 4,
        d_f: rec.d_f,
        intervals: vec![1],
        max_abs_coord: 128,
        shard_size: 4,
        stride: 1,
        // The selection with the more paths: it takes both the unseen and the nearest tokens.
        queries: QuerySampling::Unseen,
        // Both kinds of history step: the cut now, the nearest voxels before.
        policy: TokenPolicy::Cut {
            levels: 3,
            layout: HistoryLayout::NowPlusLocal,
        },
        query_radius: QUERY_RADIUS,
        query_target: Revealed::Mean,
        query_decay: 0.0,
        place_spacing: 0.0,
        place_reach: 8.0,
        reveal: Reveal::Horizon,
        zero_where_nothing: false,
        unit_targets: false,
    };
    samples(&rec, &cfg, 1, &[1, 2], None)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

/// A saved memory, loaded, then drawn (as `glam memory render` does) and cut into map tokens.
fn memory(file: &Path) -> Result<(), String> {
    let memory = Memory::load(file).map_err(|e| e.to_string())?;
    memory
        .render(&file.with_extension("png"), 10.0, Some([0.1, 1.5]))
        .map_err(|e| e.to_string())?;
    let mut history = TokenHistory::new(1, 64, 0.2, memory.voxels.d_f, TokenPolicy::Nearest);
    history.push(map_tokens(&memory.voxels, 0.2));
    history.assemble(&nalgebra::Isometry3::identity());
    Ok(())
}

/// A `glam predict` input (and so a `glam slice` shard: the same reader), read and predicted.
fn predict_input(file: &Path) -> Result<(), String> {
    thread_local! {
        static MODEL: Glam = Glam::load(&root().join("models/glam-tiny")).expect("models/glam-tiny loads");
    }
    MODEL.with(|glam| {
        let cfg: &GlamConfig = &glam.config;
        let batch = GlamBatch::from_file(file, cfg, None).map_err(|e| e.to_string())?;
        glam.run_batch(&batch)
            .map(|_| ())
            .map_err(|e| e.to_string())
    })
}

pub const TARGETS: &[Target] = &[
    Target {
        name: "config_json",
        file: "model/config.json",
        run: model_file,
        mend: None,
    },
    Target {
        name: "glam_json",
        file: "model/glam.json",
        run: model_file,
        mend: None,
    },
    Target {
        name: "tokenizer_json",
        file: "model/tokenizer.json",
        run: tokenizer,
        mend: None,
    },
    Target {
        name: "model_safetensors",
        file: "model/model.safetensors",
        run: model_file,
        mend: None,
    },
    Target {
        name: "glam_safetensors",
        file: "model/glam.safetensors",
        run: model_file,
        mend: None,
    },
    Target {
        name: "predict_input",
        file: "input.safetensors",
        run: predict_input,
        mend: None,
    },
    Target {
        name: "episodes",
        file: "episodes.json",
        run: |f| EpisodeSet::load(f).map(|_| ()).map_err(|e| e.to_string()),
        mend: None,
    },
    Target {
        name: "recording",
        file: "episode.mcap",
        run: recording,
        mend: None,
    },
    Target {
        name: "memory",
        file: "memory.bin",
        run: memory,
        mend: Some(mend_crc),
    },
    Target {
        name: "encoder_config_json",
        file: "encoder/config.json",
        run: encoder_file,
        mend: None,
    },
    Target {
        name: "encoder_preprocessor_json",
        file: "encoder/preprocessor_config.json",
        run: encoder_file,
        mend: None,
    },
    Target {
        name: "encoder_tokenizer_config_json",
        file: "encoder/tokenizer_config.json",
        run: encoder_file,
        mend: None,
    },
];

/// The files of the scratch encoder folder and where they are copied from.
const ENCODER_FILES: [(&str, &str); 5] = [
    ("config.json", "tests/fixtures/encoder/siglip/config.json"),
    (
        "model.safetensors",
        "tests/fixtures/encoder/siglip/model.safetensors",
    ),
    (
        "tokenizer.json",
        "tests/fixtures/encoder/siglip/tokenizer.json",
    ),
    (
        "tokenizer_config.json",
        "tests/fixtures/encoder/siglip/tokenizer_config.json",
    ),
    (
        "preprocessor_config.json",
        "fuzz/seeds/preprocessor_config.json",
    ),
];

/// A scratch folder holding a copy of models/glam-tiny under `model/`, for the model targets,
/// and of the tiny SigLIP under `encoder/`, for the encoder targets.
pub fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("glam-fuzz-{tag}-{}", std::process::id()));
    let model = dir.join("model");
    std::fs::create_dir_all(&model).expect("scratch folder");
    for f in [
        "config.json",
        "glam.json",
        "tokenizer.json",
        "model.safetensors",
        "glam.safetensors",
    ] {
        std::fs::copy(root().join("models/glam-tiny").join(f), model.join(f))
            .expect("copy glam-tiny");
    }
    let encoder = dir.join("encoder");
    std::fs::create_dir_all(&encoder).expect("scratch folder");
    for (f, from) in ENCODER_FILES {
        std::fs::copy(root().join(from), encoder.join(f)).expect("copy the tiny SigLIP");
    }
    dir
}

/// Runs `target` on `bytes` in `scratch` and puts the scratch file back as it was (the model
/// targets share one model folder, the encoder targets another).
pub fn run(target: &Target, scratch: &Path, bytes: &[u8]) -> Result<(), String> {
    let path = scratch.join(target.file);
    let original = (target.file.starts_with("model/") || target.file.starts_with("encoder/"))
        .then(|| std::fs::read(&path).expect("scratch model file"));
    std::fs::write(&path, bytes).expect("write the input");
    let out = (target.run)(&path);
    if let Some(o) = original {
        std::fs::write(&path, o).expect("restore the scratch model file");
    }
    out
}

/// A target's seed: a valid input to start from, and the dictionary its corpus is compressed
/// against (fuzz/corpus.rs). The shipped model's files, and files the engine wrote, committed in
/// fuzz/seeds/ (`cargo run --release --example fuzz -- --make-seeds` writes them anew).
pub fn seed_file(target: &Target) -> &'static str {
    match target.name {
        "config_json" => "models/glam-tiny/config.json",
        "glam_json" => "models/glam-tiny/glam.json",
        "tokenizer_json" => "models/glam-tiny/tokenizer.json",
        "model_safetensors" => "models/glam-tiny/model.safetensors",
        "glam_safetensors" => "models/glam-tiny/glam.safetensors",
        "predict_input" => "models/glam-tiny/example.in.safetensors",
        "episodes" => "fuzz/seeds/episodes.json",
        "recording" => "fuzz/seeds/episode.mcap",
        "memory" => "fuzz/seeds/memory.bin",
        "encoder_config_json" => ENCODER_FILES[0].1,
        "encoder_preprocessor_json" => ENCODER_FILES[4].1,
        "encoder_tokenizer_config_json" => ENCODER_FILES[3].1,
        other => panic!("no seed for {other}"),
    }
}

pub fn seed(target: &Target) -> Result<Vec<u8>, String> {
    let p = seed_file(target);
    std::fs::read(root().join(p)).map_err(|e| format!("{p}: {e}"))
}
