//! Reading `config.json` files: field access with errors that name the file and the dotted
//! field, shared by the backbones', GLaM's and the encoders' configs.

use std::path::Path;

use serde_json::Value;

use crate::model::ModelError;

/// The largest size a config field may give (2^20): products of a few of them, the tensor
/// shapes, cannot overflow.
pub(crate) const MAX_SIZE: usize = 1 << 20;

/// A JSON file, parsed.
pub(crate) fn read_json(path: &Path) -> Result<Value, ModelError> {
    let text = std::fs::read_to_string(path).map_err(|source| crate::tensor::TensorError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(
        serde_json::from_str(&text).map_err(|e| crate::tensor::TensorError::Json {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?,
    )
}

/// Field access on one JSON object, with errors naming the file and the dotted field.
#[derive(Clone, Copy)]
pub(crate) struct Fields<'a> {
    pub(crate) path: &'a Path,
    pub(crate) prefix: &'a str,
    pub(crate) obj: &'a Value,
}

impl Fields<'_> {
    pub(crate) fn err(&self, field: &str, reason: impl Into<String>) -> ModelError {
        ModelError::Config {
            path: self.path.to_path_buf(),
            field: format!("{}{field}", self.prefix),
            reason: reason.into(),
        }
    }

    pub(crate) fn get(&self, field: &str) -> Option<&Value> {
        self.obj.get(field).filter(|v| !v.is_null())
    }

    pub(crate) fn usize(&self, field: &str) -> Result<usize, ModelError> {
        match self.get(field) {
            None => Err(self.err(field, "missing (expected a positive integer)")),
            Some(v) => v
                .as_u64()
                .filter(|&n| n > 0 && n <= MAX_SIZE as u64)
                .map(|n| n as usize)
                .ok_or_else(|| {
                    self.err(
                        field,
                        format!("expected a positive integer up to {MAX_SIZE}, found {v}"),
                    )
                }),
        }
    }

    /// As [`Fields::usize`], `default` where the field is absent (Hugging Face writes only the
    /// fields that differ from its defaults).
    pub(crate) fn usize_or(&self, field: &str, default: usize) -> Result<usize, ModelError> {
        match self.get(field) {
            None => Ok(default),
            Some(_) => self.usize(field),
        }
    }

    pub(crate) fn f64_or(&self, field: &str, default: Option<f64>) -> Result<f64, ModelError> {
        match (self.get(field), default) {
            (None, Some(d)) => Ok(d),
            (None, None) => Err(self.err(field, "missing (expected a number)")),
            (Some(v), _) => v
                .as_f64()
                .ok_or_else(|| self.err(field, format!("expected a number, found {v}"))),
        }
    }

    pub(crate) fn bool_or(&self, field: &str, default: bool) -> Result<bool, ModelError> {
        match self.get(field) {
            None => Ok(default),
            Some(v) => v
                .as_bool()
                .ok_or_else(|| self.err(field, format!("expected true or false, found {v}"))),
        }
    }

    pub(crate) fn str_or<'b>(
        &'b self,
        field: &str,
        default: &'b str,
    ) -> Result<&'b str, ModelError> {
        match self.get(field) {
            None => Ok(default),
            Some(v) => v
                .as_str()
                .ok_or_else(|| self.err(field, format!("expected a string, found {v}"))),
        }
    }
}
