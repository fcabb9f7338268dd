//! Checkpoint weights over memory maps: one `model.safetensors` or the shards of
//! `model.safetensors.index.json`. Half-precision tensors stay half-size; they are widened to
//! f32 a block at a time by the ops that read them.

use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use half::{bf16, f16};
use memmap2::Mmap;
use safetensors::{Dtype, SafeTensors};

use super::TensorError;

/// The element types a checkpoint tensor may have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightDtype {
    F32,
    F16,
    BF16,
}

impl WeightDtype {
    fn size(self) -> usize {
        match self {
            WeightDtype::F32 => 4,
            WeightDtype::F16 | WeightDtype::BF16 => 2,
        }
    }
}

enum Storage {
    Mapped(Mmap),
    /// 8-byte aligned copy, for tensors built in memory or misaligned in their file.
    Owned(Vec<u64>),
}

impl Storage {
    fn bytes(&self) -> &[u8] {
        match self {
            Storage::Mapped(m) => m,
            Storage::Owned(v) => bytemuck::cast_slice(v),
        }
    }
}

/// One tensor of a checkpoint. Its bytes are aligned for its dtype (checked on load).
#[derive(Clone)]
pub struct Weight {
    pub name: String,
    pub file: PathBuf,
    pub dtype: WeightDtype,
    pub shape: Vec<usize>,
    storage: Arc<Storage>,
    offset: usize,
    len: usize,
    /// Packed for bf16 products (`Precision::Bf16`): a linear layer over this weight rounds its
    /// input to bf16 too, and accumulates in f32.
    bf16_products: bool,
}

impl std::fmt::Debug for Weight {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {:?} {:?}", self.name, self.dtype, self.shape)
    }
}

impl Weight {
    /// An f32 weight held in memory (benchmarks with random weights, tests).
    pub fn from_f32(name: &str, shape: &[usize], data: &[f32]) -> Self {
        Self::owned(name, WeightDtype::F32, shape, bytemuck::cast_slice(data))
    }

    /// A bf16 weight held in memory.
    pub fn from_bf16(name: &str, shape: &[usize], data: &[bf16]) -> Self {
        Self::owned(name, WeightDtype::BF16, shape, bytemuck::cast_slice(data))
    }

    /// An f16 weight held in memory.
    pub fn from_f16(name: &str, shape: &[usize], data: &[f16]) -> Self {
        Self::owned(name, WeightDtype::F16, shape, bytemuck::cast_slice(data))
    }

    fn owned(name: &str, dtype: WeightDtype, shape: &[usize], bytes: &[u8]) -> Self {
        let mut words = vec![0u64; bytes.len().div_ceil(8)];
        bytemuck::cast_slice_mut::<u64, u8>(&mut words)[..bytes.len()].copy_from_slice(bytes);
        Self {
            name: name.to_string(),
            file: PathBuf::from("<memory>"),
            dtype,
            shape: shape.to_vec(),
            storage: Arc::new(Storage::Owned(words)),
            offset: 0,
            len: bytes.len(),
            bf16_products: false,
        }
    }

    /// This weight packed for bf16 products, once, when a model is put at `Precision::Bf16`: a
    /// bf16 tensor as it is (no detour through f32), any other rounded to bf16 (to nearest even).
    pub fn for_bf16_products(&self) -> Self {
        let mut packed = if self.dtype == WeightDtype::BF16 {
            self.clone()
        } else {
            let values: Vec<bf16> = self.to_f32().into_iter().map(bf16::from_f32).collect();
            let mut w = Self::from_bf16(&self.name, &self.shape, &values);
            w.file = self.file.clone();
            w
        };
        packed.bf16_products = true;
        packed
    }

    /// Whether products with this weight round their other operand to bf16.
    pub fn bf16_products(&self) -> bool {
        self.bf16_products
    }

    pub fn numel(&self) -> usize {
        self.shape.iter().product()
    }

    /// Bytes this tensor occupies in memory.
    pub fn nbytes(&self) -> usize {
        self.len
    }

    fn bytes(&self) -> &[u8] {
        &self.storage.bytes()[self.offset..self.offset + self.len]
    }

    /// The values when stored as f32, borrowed without a copy.
    pub fn as_f32(&self) -> Option<&[f32]> {
        (self.dtype == WeightDtype::F32).then(|| bytemuck::cast_slice(self.bytes()))
    }

    /// Widens elements `start .. start + out.len()` (flat index) into `out`.
    pub fn read_f32(&self, start: usize, out: &mut [f32]) {
        let n = out.len();
        match self.dtype {
            WeightDtype::F32 => {
                let src: &[f32] = bytemuck::cast_slice(self.bytes());
                out.copy_from_slice(&src[start..start + n]);
            }
            WeightDtype::BF16 => {
                let src: &[u16] = bytemuck::cast_slice(self.bytes());
                for (o, &b) in out.iter_mut().zip(&src[start..start + n]) {
                    *o = f32::from_bits(u32::from(b) << 16);
                }
            }
            WeightDtype::F16 => {
                let src: &[f16] = bytemuck::cast_slice(self.bytes());
                half::slice::HalfFloatSliceExt::convert_to_f32_slice(&src[start..start + n], out);
            }
        }
    }

    /// All values widened to f32.
    pub fn to_f32(&self) -> Vec<f32> {
        let mut out = vec![0.0; self.numel()];
        self.read_f32(0, &mut out);
        out
    }
}

/// The tensors of a model directory, by name.
pub struct Checkpoint {
    /// Where the tensors came from, for error messages: the single file or the shard index.
    pub source: PathBuf,
    tensors: HashMap<String, Weight>,
}

impl Checkpoint {
    /// Opens `dir/model.safetensors`, or the shards named by `dir/model.safetensors.index.json`.
    pub fn open(dir: &Path) -> Result<Self, TensorError> {
        let index = dir.join("model.safetensors.index.json");
        let single = dir.join("model.safetensors");
        let mut tensors = HashMap::new();
        if index.exists() {
            let text = std::fs::read_to_string(&index).map_err(|source| TensorError::Io {
                path: index.clone(),
                source,
            })?;
            let json: serde_json::Value =
                serde_json::from_str(&text).map_err(|e| TensorError::Json {
                    path: index.clone(),
                    reason: e.to_string(),
                })?;
            let map = json
                .get("weight_map")
                .and_then(|m| m.as_object())
                .ok_or_else(|| TensorError::Json {
                    path: index.clone(),
                    reason: "no object field 'weight_map'".into(),
                })?;
            let mut shards: Vec<&str> = map.values().filter_map(|v| v.as_str()).collect();
            shards.sort_unstable();
            shards.dedup();
            for shard in shards {
                load_file(&dir.join(shard), &mut tensors)?;
            }
            for (name, shard) in map {
                let shard = shard.as_str().unwrap_or_default();
                match tensors.get(name) {
                    Some(w) if w.file.ends_with(shard) => {}
                    _ => {
                        return Err(TensorError::Missing {
                            path: dir.join(shard),
                            name: format!("{name} (listed in {})", index.display()),
                        })
                    }
                }
            }
        } else {
            load_file(&single, &mut tensors)?;
        }
        Ok(Self {
            source: if index.exists() { index } else { single },
            tensors,
        })
    }

    /// Opens one safetensors file.
    pub fn open_file(path: &Path) -> Result<Self, TensorError> {
        let mut tensors = HashMap::new();
        load_file(path, &mut tensors)?;
        Ok(Self {
            source: path.to_path_buf(),
            tensors,
        })
    }

    /// Every value of every tensor is finite; otherwise an error naming the first tensor (by
    /// name) that holds a NaN or infinity, the flat index and the value.
    pub fn check_finite(&self) -> Result<(), TensorError> {
        use rayon::prelude::*;
        let mut names: Vec<&String> = self.tensors.keys().collect();
        names.sort_unstable();
        let first = names.par_iter().find_map_first(|name| {
            let w = &self.tensors[*name];
            let mut buf = vec![0.0f32; 1 << 14];
            (0..w.numel()).step_by(buf.len()).find_map(|start| {
                let n = buf.len().min(w.numel() - start);
                w.read_f32(start, &mut buf[..n]);
                buf[..n]
                    .iter()
                    .position(|v| !v.is_finite())
                    .map(|i| (w, start + i, buf[i]))
            })
        });
        match first {
            Some((w, i, v)) => Err(TensorError::Value {
                path: w.file.clone(),
                name: w.name.clone(),
                reason: format!("non-finite value {v} at flat index {i}"),
            }),
            None => Ok(()),
        }
    }

    /// A checkpoint of tensors held in memory.
    pub fn from_weights(source: &str, weights: Vec<Weight>) -> Self {
        Self {
            source: PathBuf::from(source),
            tensors: weights.into_iter().map(|w| (w.name.clone(), w)).collect(),
        }
    }

    pub fn get(&self, name: &str) -> Option<&Weight> {
        self.tensors.get(name)
    }

    pub fn contains(&self, name: &str) -> bool {
        self.tensors.contains_key(name)
    }

    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.tensors.keys().map(String::as_str)
    }
}

fn load_file(path: &Path, tensors: &mut HashMap<String, Weight>) -> Result<(), TensorError> {
    let io = |source| TensorError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = File::open(path).map_err(io)?;
    // SAFETY: the file is opened read-only; checkpoints are not modified while a model runs.
    let map = unsafe { Mmap::map(&file) }.map_err(io)?;
    let storage = Arc::new(Storage::Mapped(map));
    let base = storage.bytes();
    let st = SafeTensors::deserialize(base).map_err(|e| TensorError::Corrupt {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    let mut copies = Vec::new();
    for (name, view) in st.tensors() {
        let dtype = match view.dtype() {
            Dtype::F32 => WeightDtype::F32,
            Dtype::F16 => WeightDtype::F16,
            Dtype::BF16 => WeightDtype::BF16,
            other => {
                return Err(TensorError::Dtype {
                    path: path.to_path_buf(),
                    name,
                    expected: "F32, F16 or BF16".into(),
                    found: format!("{other:?}"),
                })
            }
        };
        let offset = view.data().as_ptr() as usize - base.as_ptr() as usize;
        let w = Weight {
            name: name.clone(),
            file: path.to_path_buf(),
            dtype,
            shape: view.shape().to_vec(),
            storage: storage.clone(),
            offset,
            len: view.data().len(),
            bf16_products: false,
        };
        if !offset.is_multiple_of(dtype.size()) {
            copies.push((name, w));
        } else {
            tensors.insert(name, w);
        }
    }
    for (name, w) in copies {
        let mut owned = Weight::owned(&name, w.dtype, &w.shape, w.bytes());
        owned.file = w.file.clone();
        tensors.insert(name, owned);
    }
    Ok(())
}
