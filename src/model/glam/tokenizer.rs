//! Goal text to token ids through the model directory's `tokenizer.json`.

use std::path::{Path, PathBuf};

use crate::model::ModelError;

pub struct GoalTokenizer {
    path: PathBuf,
    inner: tokenizers::Tokenizer,
    /// The pad token the file's own padding names, where it names one.
    pad_id: Option<u32>,
}

impl GoalTokenizer {
    pub fn from_file(path: &Path) -> Result<Self, ModelError> {
        let err = |reason: String| ModelError::Config {
            path: path.to_path_buf(),
            field: "tokenizer.json".into(),
            reason,
        };
        // The tokenizers crate panics on some malformed files (an unwrap in its decoder
        // deserialisation; found by fuzzing): that is a bad file here, not a crash.
        let mut inner = std::panic::catch_unwind(|| tokenizers::Tokenizer::from_file(path))
            .map_err(|_| err("malformed (the tokenizer library could not read it)".into()))?
            .map_err(|e| err(e.to_string()))?;
        // transformers' fast tokenizer pads and truncates only when a call asks it to, whatever
        // the file says; so does this one. A file's fixed padding of 10^10 would otherwise be
        // allocated on every encode.
        let pad_id = inner.get_padding().map(|p| p.pad_id);
        inner.with_padding(None);
        inner
            .with_truncation(None)
            .map_err(|e| err(e.to_string()))?;
        Ok(Self {
            path: path.to_path_buf(),
            inner,
            pad_id,
        })
    }

    /// The pad token of the file's padding settings, where it has them.
    pub fn pad_id(&self) -> Option<i64> {
        self.pad_id.map(i64::from)
    }

    /// The id of `token` in the vocabulary (added tokens included).
    pub fn token_id(&self, token: &str) -> Option<i64> {
        self.inner.token_to_id(token).map(i64::from)
    }

    /// The ids of `text`, without special tokens.
    pub fn encode(&self, text: &str) -> Result<Vec<i64>, ModelError> {
        self.encode_ids(text, false)
    }

    /// The ids of `text` with the special tokens the file's post-processor adds (an encoder's
    /// start and end of text).
    pub fn encode_special(&self, text: &str) -> Result<Vec<i64>, ModelError> {
        self.encode_ids(text, true)
    }

    fn encode_ids(&self, text: &str, special: bool) -> Result<Vec<i64>, ModelError> {
        let enc = self
            .inner
            .encode(text, special)
            .map_err(|e| ModelError::Config {
                path: self.path.clone(),
                field: "tokenizer.json".into(),
                reason: format!("cannot encode {text:?}: {e}"),
            })?;
        Ok(enc.get_ids().iter().map(|&i| i64::from(i)).collect())
    }
}
