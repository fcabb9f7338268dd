//! Compute backends. `cpu` is the reference path every other backend is checked against.

pub mod cpu;
pub mod gpu;
