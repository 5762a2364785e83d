//! `bn_sim._native`: the bearing-nav simulator for Python.
//!
//! The pure-Python package `bn_sim` (python/bn_sim/__init__.py) wraps these
//! functions with keyword arguments, argument checks and per-field arrays;
//! use that. Every function runs the simulation with the GIL released, in
//! parallel over trials (rayon), and deterministically per (seed, trial
//! index).
//!
//! Long calls run in chunks of trials (about a quarter of a second each);
//! between chunks they take the GIL back briefly and check for signals, so
//! Ctrl-C raises `KeyboardInterrupt` within about a second. Outputs are checked
//! against a size limit (`max_bytes`, default
//! [`DEFAULT_MAX_OUTPUT_BYTES`]) before anything is allocated, and thread
//! counts against [`MAX_THREADS`]. No Rust panic reaches Python: NumPy's C
//! API is set up at import (where the numpy crate would panic if a pending
//! Ctrl-C interrupted its lazy set-up), and a panic in the simulator (a bug)
//! is a `RuntimeError`.
//!
//! The modules, by concern: `scenario` (scenarios and weights), `generate`,
//! `summarize`, `replay`, `lstm` (weights files, training windows, the raw
//! network), `mcap` (recordings for Foxglove), `catalog` (fields, presets,
//! methods), `sizes` (the output size limit), `chunks` (the worker pool and
//! chunked runs), `errors` (Rust errors as Python exceptions) and
//! `numpy_init` (NumPy set up at import).

extern crate alloc;

mod catalog;
mod chunks;
mod errors;
mod generate;
mod lstm;
mod mcap;
mod numpy_init;
mod replay;
mod scan_record;
mod scenario;
mod sizes;
mod summarize;

use bn_sim::limits::{DEFAULT_MAX_OUTPUT_BYTES, MAX_THREADS};
use bn_sim::record::ROW_WIDTH;
use pyo3::prelude::*;

/// The native half of the `bn_sim` package.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    numpy_init::init_numpy(m)?;
    m.add_function(wrap_pyfunction!(scenario::resolve_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(generate::generate, m)?)?;
    m.add_function(wrap_pyfunction!(summarize::summarize, m)?)?;
    m.add_function(wrap_pyfunction!(mcap::record_mcap, m)?)?;
    m.add_function(wrap_pyfunction!(replay::replay, m)?)?;
    m.add_function(wrap_pyfunction!(scan_record::record_scans, m)?)?;
    m.add_function(wrap_pyfunction!(catalog::fields, m)?)?;
    m.add_function(wrap_pyfunction!(catalog::presets, m)?)?;
    m.add_function(wrap_pyfunction!(catalog::methods, m)?)?;
    m.add_function(wrap_pyfunction!(catalog::describe_methods, m)?)?;
    m.add_function(wrap_pyfunction!(catalog::method_info, m)?)?;
    m.add_function(wrap_pyfunction!(lstm::weights_config, m)?)?;
    m.add_function(wrap_pyfunction!(lstm::windows, m)?)?;
    m.add_function(wrap_pyfunction!(lstm::lstm_forward, m)?)?;
    m.add_function(wrap_pyfunction!(sizes::check_output, m)?)?;
    m.add("ROW_WIDTH", ROW_WIDTH)?;
    // The output limit a call takes without `max_bytes`, and the most
    // worker threads a call may ask for.
    m.add("DEFAULT_MAX_BYTES", DEFAULT_MAX_OUTPUT_BYTES)?;
    m.add("MAX_THREADS", MAX_THREADS)?;
    // The crate's version, which is also the wheel's (maturin reads it).
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
