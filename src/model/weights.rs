//! Weight lookup by prefix descent, so the layer tree mirrors the checkpoint's names.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::rc::Rc;

use crate::tensor::{Checkpoint, Weight};

use super::ModelError;

/// A view of a checkpoint under a dotted name prefix.
#[derive(Clone)]
pub struct Weights<'a> {
    ckpt: &'a Checkpoint,
    prefix: String,
    /// Every tensor read through this view or its descendants, with its size in bytes.
    used: Rc<RefCell<BTreeMap<String, usize>>>,
}

impl<'a> Weights<'a> {
    pub fn new(ckpt: &'a Checkpoint) -> Self {
        Self {
            ckpt,
            prefix: String::new(),
            used: Rc::default(),
        }
    }

    /// The view one level down: `pp("layers").pp(3)` reads `layers.3.*`.
    pub fn pp(&self, part: impl std::fmt::Display) -> Self {
        let prefix = if self.prefix.is_empty() {
            part.to_string()
        } else {
            format!("{}.{part}", self.prefix)
        };
        Self {
            ckpt: self.ckpt,
            prefix,
            used: self.used.clone(),
        }
    }

    fn full(&self, name: &str) -> String {
        if self.prefix.is_empty() {
            name.to_string()
        } else {
            format!("{}.{name}", self.prefix)
        }
    }

    pub fn contains(&self, name: &str) -> bool {
        self.ckpt.contains(&self.full(name))
    }

    /// The tensor `name`, which must have `shape`.
    pub fn get(&self, name: &str, shape: &[usize]) -> Result<Weight, ModelError> {
        let full = self.full(name);
        let w = self.ckpt.get(&full).ok_or_else(|| ModelError::MissingTensor {
            path: self.ckpt.source.clone(),
            name: full.clone(),
        })?;
        if w.shape != shape {
            return Err(ModelError::TensorShape {
                path: w.file.clone(),
                name: full,
                expected: shape.to_vec(),
                found: w.shape.clone(),
            });
        }
        self.used.borrow_mut().insert(full, w.nbytes());
        Ok(w.clone())
    }

    /// Bytes of all tensors read so far through this view tree.
    pub fn used_bytes(&self) -> usize {
        self.used.borrow().values().sum()
    }

    /// A small tensor (norm weights, biases, per-head scalars) widened to f32.
    pub fn get_f32(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>, ModelError> {
        Ok(self.get(name, shape)?.to_f32())
    }
}
