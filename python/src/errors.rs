//! Rust errors as Python exceptions, with their whole chain of causes, and
//! panics (bugs) as `RuntimeError`.

use bn_sim::SimError;
use pyo3::exceptions::{PyMemoryError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// `why` for an I/O error: `does not exist`, `is a directory`, else the
/// system's message.
pub(crate) fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "does not exist".into(),
        std::io::ErrorKind::IsADirectory => "is a directory".into(),
        _ => e.to_string(),
    }
}

/// An error with every cause in its chain: `invalid weights file `x`:
/// tensor `lstm.weight_ih_l0` must be F32`. A cause whose text the message
/// already holds is not repeated.
pub(crate) fn error_chain(e: &(dyn core::error::Error + 'static)) -> String {
    let mut message = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = match c.downcast_ref::<std::io::Error>() {
            Some(io) => io_reason(io),
            None => c.to_string(),
        };
        if !text.is_empty() && !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
        cause = c.source();
    }
    message
}

/// A simulator error as a Python exception with its whole chain of causes:
/// `ValueError` (bad input, too large a request), `MemoryError` (the
/// allocator refused).
pub(crate) fn sim_error(e: SimError) -> PyErr {
    match &e {
        SimError::TooLarge { .. } => PyValueError::new_err(format!(
            "{}; pass a larger max_bytes= (or set bn_sim.MAX_BYTES) to allow it, or ask for \
             fewer trials or steps per call (indices= splits a run into calls)",
            error_chain(&e)
        )),
        SimError::AllocationFailed { .. } => PyMemoryError::new_err(error_chain(&e)),
        _ => PyValueError::new_err(error_chain(&e)),
    }
}

/// Any other error (JSON, a name that does not parse) as `ValueError`, with
/// its chain of causes.
pub(crate) fn value_error<E: core::error::Error + 'static>(e: E) -> PyErr {
    PyValueError::new_err(error_chain(&e))
}

/// A scenario error as `ValueError`, saying which input was wrong: the
/// scenario dict, or the overrides (the keyword arguments of the call).
pub(crate) fn scenario_error(e: SimError) -> PyErr {
    match e {
        SimError::Document { message } => {
            PyValueError::new_err(format!("invalid scenario dict: {message}"))
        }
        SimError::Overrides { message } => PyValueError::new_err(format!(
            "invalid scenario overrides (the keyword arguments that override scenario fields): \
             {message}"
        )),
        other => sim_error(other),
    }
}

/// Runs `f`, turning a panic (a bug in the simulator) into `RuntimeError`
/// rather than letting it reach Python as `PanicException`.
pub(crate) fn guarded<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    std::panic::catch_unwind(core::panic::AssertUnwindSafe(f)).unwrap_or_else(|payload| {
        let what = payload
            .downcast_ref::<&str>()
            .map(|s| (*s).to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        Err(PyRuntimeError::new_err(format!(
            "internal error in bn_sim (a bug; please report it): {what}"
        )))
    })
}
