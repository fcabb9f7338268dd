//! The GLaM engine from Python (`import glam`): the predictor on numpy arrays with the tensor
//! names of `glam predict`, the spatiotemporal memory, the GLaM Nav agent with Habitat's agent
//! interface, and the built-in simulator. Every error of the engine becomes a `ValueError` with
//! the engine's message.

mod agent;
mod arrays;
mod memory;
mod observation;
mod predictor;
mod sim;

use pyo3::prelude::*;

#[pymodule]
fn _glam(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<predictor::Predictor>()?;
    m.add_class::<predictor::Context>()?;
    m.add_class::<memory::Memory>()?;
    m.add_class::<agent::NavAgent>()?;
    m.add_class::<sim::Sim>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
