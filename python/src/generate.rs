//! `generate`: every step of every trial, one NumPy array per field.

use bn_sim::limits::try_with_capacity;
use bn_sim::metrics::TrialSummary;
use bn_sim::record::{FIELDS, ROW_WIDTH, record_trials};
use bn_sim::{Method, Scenario};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;

use crate::chunks::{pool, run_chunked};
use crate::errors::{guarded, sim_error, value_error};
use crate::scenario::models_for;
use crate::sizes::{checked_output, limit};

/// The recorded trials: one float32 array per field of [`FIELDS`] (in that
/// order; `[trials, steps, width]`, or `[trials, steps]` for width 1), then
/// [`LostColumns`].
type Generated<'py> = (
    Vec<Bound<'py, PyAny>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<i64>>,
);

/// Lost flags `[trials]` and the step each trial was lost at (`-1` if never).
type LostColumns<'py> = (Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<i64>>);

/// The lost flags and lost-at steps of `summaries`, as NumPy arrays.
pub(crate) fn lost_columns<'py>(py: Python<'py>, summaries: &[TrialSummary]) -> LostColumns<'py> {
    (
        PyArray1::from_vec(py, summaries.iter().map(|s| s.lost).collect()),
        PyArray1::from_vec(
            py,
            summaries
                .iter()
                .map(|s| s.lost_at_step.map_or(-1, i64::from))
                .collect(),
        ),
    )
}

/// Runs trials `indices` of the scenario (a JSON document from
/// `resolve_scenario`) with `method` and records every step. The output
/// (`trials × steps × 100 + trials × 17` bytes) must be at most `max_bytes`.
#[pyfunction]
#[pyo3(signature = (scenario, method, indices, weights=None, truth_probability=None, threads=0, max_bytes=None))]
#[allow(clippy::too_many_arguments, reason = "mirrors the Python keyword API")]
pub(crate) fn generate<'py>(
    py: Python<'py>,
    scenario: &str,
    method: &str,
    indices: Vec<usize>,
    weights: Option<String>,
    truth_probability: Option<f64>,
    threads: usize,
    max_bytes: Option<u64>,
) -> PyResult<Generated<'py>> {
    let scenario: Scenario = serde_json::from_str(scenario).map_err(value_error)?;
    let method: Method = method.parse().map_err(sim_error)?;
    let pool = pool(threads)?;
    let trials = indices.len();
    let steps = scenario.steps;
    // A team records one row per agent and step: `[trials, steps, agents, …]`.
    let agents = scenario.team.agents.max(1);
    checked_output(
        "generate",
        trials,
        steps.saturating_mul(agents),
        limit(max_bytes),
    )?;
    let models = py.detach(|| guarded(|| models_for(weights.as_deref(), &scenario)))?;
    // One contiguous array per field, filled chunk by chunk in a single pass
    // over each chunk's rows (NumPy's strided copies of the same split are
    // several times slower).
    let mut columns = FIELDS
        .iter()
        .map(|f| {
            // Within the checked size, so it fits in usize.
            let len = trials
                .saturating_mul(steps)
                .saturating_mul(agents)
                .saturating_mul(f.width);
            try_with_capacity::<f32>(len, &format!("the `{}` array", f.name))
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(sim_error)?;
    let mut summaries: Vec<TrialSummary> = Vec::with_capacity(trials);
    // `record_trials` runs trial by trial: chunks of any size keep every
    // worker busy.
    run_chunked(py, &pool, trials, 1, |chunk| {
        let recording = record_trials(
            &scenario,
            method,
            &models,
            truth_probability,
            &indices[chunk],
        )
        .map_err(sim_error)?;
        append_fields(&recording.rows, &mut columns);
        summaries.extend(recording.summaries);
        Ok(())
    })?;
    let (lost, lost_at) = lost_columns(py, &summaries);
    let mut arrays = Vec::with_capacity(FIELDS.len());
    for (field, column) in FIELDS.iter().zip(columns) {
        let flat = PyArray1::from_vec(py, column);
        let array = match (agents, field.width) {
            (1, 1) => flat.reshape([trials, steps])?.into_any(),
            (1, w) => flat.reshape([trials, steps, w])?.into_any(),
            (n, 1) => flat.reshape([trials, steps, n])?.into_any(),
            (n, w) => flat.reshape([trials, steps, n, w])?.into_any(),
        };
        arrays.push(array);
    }
    Ok((arrays, lost, lost_at))
}

/// Appends `[n, ROW_WIDTH]` rows to one contiguous column block per field.
fn append_fields(rows: &[f32], columns: &mut [Vec<f32>]) {
    for row in rows.chunks_exact(ROW_WIDTH) {
        for (field, column) in FIELDS.iter().zip(columns.iter_mut()) {
            if let Some(values) = row.get(field.offset..field.offset + field.width) {
                column.extend_from_slice(values);
            }
        }
    }
}
