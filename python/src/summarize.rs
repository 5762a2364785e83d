//! `summarize`: the per-trial errors only (what `bn-cli eval` reports).

use bn_sim::limits::{check_output_bytes, product};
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
/// each trial was lost at (`-1` if never), then the scenario's own columns
/// by name ([`extra_columns`]).
type Summaries<'py> = (
    [Bound<'py, PyArray1<f64>>; 5],
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<i64>>,
    Vec<(&'static str, Bound<'py, PyArray1<f64>>)>,
);

/// A per-trial column that only some scenarios have.
type Extra = (&'static str, fn(&TrialSummary) -> f64);

/// The several-targets columns (a scenario with scans; docs/targets.md).
const TARGETS: [Extra; 6] = [
    ("gospa", |s| s.targets.map_or(f64::NAN, |t| t.gospa)),
    ("gospa_localisation", |s| {
        s.targets.map_or(f64::NAN, |t| t.localisation)
    }),
    ("missed_targets", |s| {
        s.targets.map_or(f64::NAN, |t| t.missed)
    }),
    ("false_tracks", |s| {
        s.targets.map_or(f64::NAN, |t| t.false_tracks)
    }),
    ("identity_switches", |s| {
        s.targets.map_or(f64::NAN, |t| f64::from(t.switches))
    }),
    ("wrong_target_steps", |s| {
        s.targets
            .map_or(f64::NAN, |t| f64::from(t.wrong_target_steps))
    }),
];

/// The stand-off columns (a scenario with `[standoff]`; docs/standoff.md).
const STANDOFF: [Extra; 5] = [
    ("range_rms", |s| {
        s.standoff.map_or(f64::NAN, |t| t.range_rms)
    }),
    ("sector_kept", |s| {
        s.standoff.map_or(f64::NAN, |t| t.sector_kept)
    }),
    ("angle_rms_deg", |s| {
        s.standoff.map_or(f64::NAN, |t| t.angle_rms_deg)
    }),
    ("sector_violations", |s| {
        s.standoff
            .map_or(f64::NAN, |t| f64::from(t.sector_violations))
    }),
    ("band_violations", |s| {
        s.standoff
            .map_or(f64::NAN, |t| f64::from(t.band_violations))
    }),
];

/// The columns `scenario` adds to the five every summary has.
pub(crate) fn extra_columns(scenario: &Scenario) -> Vec<Extra> {
    let mut out = Vec::new();
    if scenario.has_scans() {
        out.extend(TARGETS);
    }
    if scenario.standoff.is_some() {
        out.extend(STANDOFF);
    }
    out
}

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
    let extra = extra_columns(&scenario);
    let bytes = checked_output("summarize", indices.len(), scenario.steps, u64::MAX)?;
    let extra_bytes = product(&[indices.len(), extra.len(), 8]);
    check_output_bytes(
        &format!("the summaries of {} trials", indices.len()),
        extra_bytes.and_then(|b| b.checked_add(bytes)),
        limit(max_bytes),
    )
    .map_err(sim_error)?;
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
        extra
            .into_iter()
            .map(|(name, f)| (name, column(f)))
            .collect(),
    ))
}
