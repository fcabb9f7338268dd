//! Host tensors and the safetensors files they come from and go to.

mod checkpoint;
mod error;
mod host;
mod io;
pub mod random;

pub use checkpoint::{Checkpoint, Weight, WeightDtype};
pub use error::TensorError;
pub use host::{IntTensor, Tensor};
pub use io::{read_tensors, write_tensors, FileTensor, OutTensor};
