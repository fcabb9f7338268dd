//! The GLaM engine from Python (`import glam`): the predictor on numpy arrays with the tensor
//! names of `glam predict`, the spatiotemporal memory, the GLaM Nav agent with Habitat's agent
//! interface, and the built-in simulator. Every error of the engine becomes a `ValueError` with
//! the engine's message.

mod agent;
mod arrays;
mod encoder;
mod memory;
mod observation;
mod predictor;
mod sim;

use pyo3::prelude::*;

// The engine's allocator for its own allocations here too: the `glam` binary's, which keeps
// freed activations' pages (glam_engine::alloc says why).
#[global_allocator]
static ALLOC: glam_engine::alloc::MiMalloc = glam_engine::alloc::MiMalloc;

/// Runs the `glam` command with `args` (without the program's name) in this process, as the
/// binary would: `glam.cli(["eval", "--agent", "frontier", "--out", "runs/x"])`. Its failure
/// raises ValueError with the command's message. The GIL is released while it runs.
#[pyfunction]
fn cli(py: Python<'_>, args: Vec<String>) -> PyResult<()> {
    py.detach(|| glam_engine::cli::run(&args).map_err(|e| e.to_string()))
        .map_err(arrays::value_error)
}

#[pymodule]
fn _glam(m: &Bound<'_, PyModule>) -> PyResult<()> {
    glam_engine::alloc::keep_freed_pages();
    m.add_class::<predictor::Predictor>()?;
    m.add_class::<predictor::Context>()?;
    m.add_class::<memory::Memory>()?;
    m.add_class::<agent::NavAgent>()?;
    m.add_class::<encoder::Encoder>()?;
    m.add_class::<sim::Sim>()?;
    m.add_function(wrap_pyfunction!(cli, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
