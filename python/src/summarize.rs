//! `summarize`: the per-trial errors only (what `bn-cli eval` reports).

use bn_sim::metrics::TrialSummary;
use bn_sim::record::summarize_trials;
use bn_sim::runner::{RunnerKind, runner_for};
use bn_sim::{Method, Scenario};
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::chunks::{pool, run_chunked};
use crate::errors::{guarded, sim_error, value_error};
use crate::generate::lost_columns;
use crate::scenario::models_for;
use crate::sizes::{checked_output, limit};

/// Per-trial summaries only (no per-step arrays), for trials `indices`:
/// `(control_whole, control_last, estimation_whole, estimation_last,
/// mean_target_speed)` as float64 `[trials]`, then lost flags and the step
/// each trial was lost at (`-1` if never).
type Summaries<'py> = (
    [Bound<'py, PyArray1<f64>>; 5],
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<i64>>,
);

/// Runs trials `indices` of the scenario with `method` and returns only
/// their summaries (what `bn-cli eval` reports per trial). The output
/// (`trials × 57` bytes) must be at most `max_bytes`.
#[pyfunction]
#[pyo3(signature = (scenario, method, indices, weights=None, truth_probability=None, threads=0, max_bytes=None))]
#[allow(clippy::too_many_arguments, reason = "mirrors the Python keyword API")]
pub(crate) fn summarize<'py>(
    py: Python<'py>,
    scenario: &str,
    method: &str,
    indices: Vec<usize>,
    weights: Option<String>,
    truth_probability: Option<f64>,
    threads: usize,
    max_bytes: Option<u64>,
) -> PyResult<Summaries<'py>> {
    let scenario: Scenario = serde_json::from_str(scenario).map_err(value_error)?;
    let method: Method = method.parse().map_err(sim_error)?;
    let pool = pool(threads)?;
    checked_output("summarize", indices.len(), scenario.steps, limit(max_bytes))?;
    let models = py.detach(|| guarded(|| models_for(weights.as_deref(), &scenario)))?;
    let mut summaries: Vec<TrialSummary> = Vec::with_capacity(indices.len());
    // Whole batches of the runner per worker (Deghat's lanes, the lock-step
    // LSTM): smaller chunks would run a batch on one worker.
    let batch = match runner_for(&scenario, method, &models, truth_probability) {
        RunnerKind::PerTrial => 1,
        RunnerKind::Lanes => bn_sim::batch::LANES,
        RunnerKind::Lockstep(batch) => batch,
    };
    run_chunked(py, &pool, indices.len(), batch, |chunk| {
        let part = summarize_trials(
            &scenario,
            method,
            &models,
            truth_probability,
            &indices[chunk],
            &|_| {},
        )
        .map_err(sim_error)?;
        summaries.extend(part);
        Ok(())
    })?;
    let (lost, lost_at) = lost_columns(py, &summaries);
    let column =
        |f: fn(&TrialSummary) -> f64| PyArray1::from_vec(py, summaries.iter().map(f).collect());
    Ok((
        [
            column(|s| s.control.whole),
            column(|s| s.control.last),
            column(|s| s.estimation.whole),
            column(|s| s.estimation.last),
            column(|s| s.mean_target_speed),
        ],
        lost,
        lost_at,
    ))
}
