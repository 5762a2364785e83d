//! NumPy's C API set up at import, with a pending Ctrl-C held back meanwhile.

use core::sync::atomic::{AtomicBool, Ordering};

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError};
use pyo3::prelude::*;

use crate::errors::guarded;

/// A SIGINT that arrived while NumPy's C API was being set up at import.
static SIGINT_HELD: AtomicBool = AtomicBool::new(false);

/// Called for a SIGINT that arrives while NumPy's C API is set up at
/// import: notes it, to raise `KeyboardInterrupt` once that is done.
#[pyfunction]
fn _hold_sigint(_signum: &Bound<'_, PyAny>, _frame: &Bound<'_, PyAny>) {
    SIGINT_HELD.store(true, Ordering::SeqCst);
}

/// Sets up what the numpy crate otherwise sets up lazily, on the first
/// array a call returns, and panics over if that fails: the NumPy C API,
/// the dtypes and the shared borrow checking. A Ctrl-C pending at that
/// point made its Python calls raise `KeyboardInterrupt`, which reached
/// Python as `PanicException`; here, at import, a SIGINT is held back
/// meanwhile and raised as `KeyboardInterrupt` after.
pub(crate) fn init_numpy(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    py.check_signals()?;
    let signal = py.import("signal")?;
    let sigint = signal.getattr("SIGINT")?;
    let previous = signal.call_method1("getsignal", (&sigint,))?;
    let hold = wrap_pyfunction!(_hold_sigint, m)?;
    // Only the main thread may set a handler, and only it runs them: in
    // another thread no KeyboardInterrupt can arise here. A handler set
    // from C (`getsignal` gives None) could not be put back: leave it.
    let held = !previous.is_none() && signal.call_method1("signal", (&sigint, &hold)).is_ok();
    let touched = guarded(|| {
        let a = PyArray1::<f32>::from_vec(py, vec![0.0]);
        a.reshape([1, 1])?;
        a.try_readonly()
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        PyArray1::<f64>::from_vec(py, vec![0.0]);
        PyArray1::<bool>::from_vec(py, vec![false]);
        PyArray1::<i64>::from_vec(py, vec![0]);
        Ok(())
    });
    if held {
        signal.call_method1("signal", (&sigint, &previous))?;
    }
    touched?;
    if SIGINT_HELD.swap(false, Ordering::SeqCst) {
        return Err(PyKeyboardInterrupt::new_err(()));
    }
    py.check_signals()
}
