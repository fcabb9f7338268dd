//! Weight lookup by prefix descent, so the layer tree mirrors the checkpoint's names.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::rc::Rc;

use crate::tensor::random::random_weight;
use crate::tensor::{Checkpoint, Weight, WeightDtype};

use super::ModelError;

#[derive(Clone, Copy)]
enum Source<'a> {
    Checkpoint(&'a Checkpoint),
    /// Every tensor drawn at random on request, at the shape asked for.
    Random {
        seed: u64,
        dtype: WeightDtype,
    },
}

/// A view of a checkpoint (or of random weights) under a dotted name prefix.
#[derive(Clone)]
pub struct Weights<'a> {
    source: Source<'a>,
    prefix: String,
    /// Every tensor read through this view or its descendants, with its size in bytes.
    used: Rc<RefCell<BTreeMap<String, usize>>>,
}

impl<'a> Weights<'a> {
    pub fn new(ckpt: &'a Checkpoint) -> Self {
        Self {
            source: Source::Checkpoint(ckpt),
            prefix: String::new(),
            used: Rc::default(),
        }
    }

    /// Random weights of `dtype`: benchmarks at real sizes with no checkpoint. Optional tensors
    /// (`contains`) are absent, so heads are tied.
    pub fn random(seed: u64, dtype: WeightDtype) -> Self {
        Self {
            source: Source::Random { seed, dtype },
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
            source: self.source,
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
        match self.source {
            Source::Checkpoint(c) => c.contains(&self.full(name)),
            Source::Random { .. } => false,
        }
    }

    /// The tensor `name`, which must have `shape`.
    pub fn get(&self, name: &str, shape: &[usize]) -> Result<Weight, ModelError> {
        let full = self.full(name);
        let ckpt = match self.source {
            Source::Checkpoint(c) => c,
            Source::Random { seed, dtype } => {
                let w = random_weight(seed, &full, shape, dtype);
                self.used.borrow_mut().insert(full, w.nbytes());
                return Ok(w);
            }
        };
        let w = ckpt.get(&full).ok_or_else(|| ModelError::MissingTensor {
            path: ckpt.source.clone(),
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
