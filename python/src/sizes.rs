//! Output sizes, checked against the size limit (`max_bytes`) before
//! anything is allocated.

use bn_sim::limits::{DEFAULT_MAX_OUTPUT_BYTES, check_output_bytes, product};
use bn_sim::record::{method_runs_bytes, recording_bytes, recording_what};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::sim_error;

/// Bytes per trial that `generate` returns besides the recorded steps:
/// `lost` (bool), `lost_at_step` and `indices` (int64).
const GENERATE_TRIAL_BYTES: usize = 1 + 8 + 8;

/// Bytes per trial that `summarize` returns: five float64 columns, `lost`
/// (bool), `lost_at_step` and `indices` (int64).
const SUMMARY_TRIAL_BYTES: usize = 5 * 8 + 1 + 8 + 8;

/// The output limit of a call: `max_bytes`, or [`DEFAULT_MAX_OUTPUT_BYTES`].
pub(crate) fn limit(max_bytes: Option<u64>) -> u64 {
    max_bytes.unwrap_or(DEFAULT_MAX_OUTPUT_BYTES)
}

/// The output size of a call of kind `kind` (`generate`, `summarize`:
/// `count` trials of `steps` steps; `record_mcap`: `count` methods of one
/// trial of `steps` steps), checked against `max_bytes`.
pub(crate) fn checked_output(
    kind: &str,
    count: usize,
    steps: usize,
    max_bytes: u64,
) -> PyResult<u64> {
    let (what, bytes) = match kind {
        "generate" => (
            recording_what(count, steps),
            recording_bytes(count, steps)
                .and_then(|b| b.checked_add(product(&[count, GENERATE_TRIAL_BYTES])?)),
        ),
        "summarize" => (
            format!("the summaries of {count} trials"),
            product(&[count, SUMMARY_TRIAL_BYTES]),
        ),
        "record_mcap" => (
            format!("the recording of {count} methods x {steps} steps"),
            method_runs_bytes(count, steps),
        ),
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown kind `{other}` (generate, summarize, record_mcap)"
            )));
        }
    };
    check_output_bytes(&what, bytes, max_bytes).map_err(sim_error)
}

/// The bytes a call of `kind` (`generate`, `summarize`: `count` trials of
/// `steps` steps; `record_mcap`: `count` methods of one trial of `steps`
/// steps) returns or holds; `ValueError` stating that size and the limit
/// when it is over `max_bytes` (default `DEFAULT_MAX_BYTES`) or overflows.
#[pyfunction]
#[pyo3(signature = (kind, count, steps, max_bytes=None))]
pub(crate) fn check_output(
    kind: &str,
    count: usize,
    steps: usize,
    max_bytes: Option<u64>,
) -> PyResult<u64> {
    checked_output(kind, count, steps, limit(max_bytes))
}
