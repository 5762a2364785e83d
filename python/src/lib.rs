//! `bn_sim._native`: the bearing-nav simulator for Python.
//!
//! The pure-Python package `bn_sim` (python/bn_sim/__init__.py) wraps these
//! functions with keyword arguments, argument checks and per-field arrays;
//! use that. Every function runs the simulation with the GIL released, in
//! parallel over trials (rayon), and deterministically per (seed, trial
//! index).

extern crate alloc;

use alloc::sync::Arc;
use std::path::Path;

use bn_estimators::lstm::{Frame, LoadedModel, ModelConfig, Normalization};
use bn_sim::method::Registry;
use bn_sim::metrics::TrialSummary;
use bn_sim::record::{self, FIELDS, ROW_WIDTH, Recording, record_trials, summarize_trials};
use bn_sim::{Method, Models, Scenario, SimError};
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// A simulator error as Python's `ValueError`, with the full message.
fn value_error(e: impl core::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A scenario error as `ValueError`, saying which input was wrong: the
/// scenario dict, or the overrides (the keyword arguments of the call).
fn scenario_error(e: SimError) -> PyErr {
    match e {
        SimError::Document { message } => {
            PyValueError::new_err(format!("invalid scenario dict: {message}"))
        }
        SimError::Overrides { message } => PyValueError::new_err(format!(
            "invalid scenario overrides (the keyword arguments that override scenario fields): \
             {message}"
        )),
        other => value_error(other),
    }
}

/// Runs `f` on a pool of `threads` workers (0 = one per core).
fn on_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start worker threads: {e}")))?;
    Ok(pool.install(f))
}

fn load_weights(path: &str) -> Result<LoadedModel, SimError> {
    let models = Models::with_lstm_file(Path::new(path))?;
    let model = models.lstm.ok_or(SimError::MissingWeights)?;
    Ok(Arc::unwrap_or_clone(model))
}

/// The models for an optional weights file.
fn models_for(weights: Option<&str>, scenario: &Scenario) -> PyResult<Models> {
    let models = match weights {
        Some(path) => Models {
            lstm: Some(Arc::new(load_weights(path).map_err(value_error)?)),
            ..Models::default()
        },
        None => Models::default(),
    };
    // A misspelt `estimators=` / `controllers=` table is an error, as in bn-cli.
    Registry::builtin()
        .check_tables(scenario, &models)
        .map_err(value_error)?;
    Ok(models)
}

/// Resolves a scenario to its full JSON document.
///
/// `kind` is `"preset"` (source is a preset name), `"path"` (a `.toml` or
/// `.json` file) or `"document"` (source is a JSON scenario document that
/// names its `base` preset). `overrides` is a JSON object merged on top.
#[pyfunction]
fn resolve_scenario(py: Python<'_>, source: &str, kind: &str, overrides: &str) -> PyResult<String> {
    let overrides: serde_json::Value = serde_json::from_str(overrides).map_err(value_error)?;
    py.detach(|| {
        let base = match kind {
            "preset" => Scenario::preset(source),
            "path" => Scenario::parse_file(Path::new(source)),
            "document" => serde_json::from_str(source)
                .map_err(|e| SimError::Document {
                    message: e.to_string(),
                })
                .and_then(Scenario::parse_value),
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown scenario kind `{other}` (preset, path, document)"
                )));
            }
        }
        .map_err(scenario_error)?;
        let scenario = base.with_overrides(overrides).map_err(scenario_error)?;
        serde_json::to_string(&scenario).map_err(value_error)
    })
}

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

fn lost_columns<'py>(py: Python<'py>, summaries: &[TrialSummary]) -> LostColumns<'py> {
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
/// `resolve_scenario`) with `method` and records every step.
#[pyfunction]
#[pyo3(signature = (scenario, method, indices, weights=None, truth_probability=None, threads=0))]
fn generate<'py>(
    py: Python<'py>,
    scenario: &str,
    method: &str,
    indices: Vec<usize>,
    weights: Option<String>,
    truth_probability: Option<f64>,
    threads: usize,
) -> PyResult<Generated<'py>> {
    let scenario: Scenario = serde_json::from_str(scenario).map_err(value_error)?;
    let method: Method = method.parse().map_err(value_error)?;
    let recording: Recording = py.detach(|| -> PyResult<Recording> {
        let models = models_for(weights.as_deref(), &scenario)?;
        on_pool(threads, || {
            record_trials(&scenario, method, &models, truth_probability, &indices)
                .map_err(value_error)
        })?
    })?;
    let trials = recording.trials();
    let (lost, lost_at) = lost_columns(py, &recording.summaries);
    let steps = recording.steps;
    // One contiguous array per field, split here in a single pass (NumPy's
    // strided copies of the same split are several times slower).
    let columns = py.detach(|| split_fields(&recording.rows));
    let mut arrays = Vec::with_capacity(FIELDS.len());
    for (field, column) in FIELDS.iter().zip(columns) {
        let flat = PyArray1::from_vec(py, column);
        let array = if field.width == 1 {
            flat.reshape([trials, steps])?.into_any()
        } else {
            flat.reshape([trials, steps, field.width])?.into_any()
        };
        arrays.push(array);
    }
    Ok((arrays, lost, lost_at))
}

/// Splits `[n, ROW_WIDTH]` rows into one contiguous column block per field.
fn split_fields(rows: &[f32]) -> Vec<Vec<f32>> {
    let n = rows.len() / ROW_WIDTH;
    let mut columns: Vec<Vec<f32>> = FIELDS
        .iter()
        .map(|f| Vec::with_capacity(n * f.width))
        .collect();
    for row in rows.chunks_exact(ROW_WIDTH) {
        for (field, column) in FIELDS.iter().zip(columns.iter_mut()) {
            column.extend_from_slice(&row[field.offset..field.offset + field.width]);
        }
    }
    columns
}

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
/// their summaries (what `bn-cli eval` reports per trial).
#[pyfunction]
#[pyo3(signature = (scenario, method, indices, weights=None, truth_probability=None, threads=0))]
fn summarize<'py>(
    py: Python<'py>,
    scenario: &str,
    method: &str,
    indices: Vec<usize>,
    weights: Option<String>,
    truth_probability: Option<f64>,
    threads: usize,
) -> PyResult<Summaries<'py>> {
    let scenario: Scenario = serde_json::from_str(scenario).map_err(value_error)?;
    let method: Method = method.parse().map_err(value_error)?;
    let summaries = py.detach(|| -> PyResult<Vec<TrialSummary>> {
        let models = models_for(weights.as_deref(), &scenario)?;
        on_pool(threads, || {
            summarize_trials(
                &scenario,
                method,
                &models,
                truth_probability,
                &indices,
                &|_| {},
            )
            .map_err(value_error)
        })?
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

/// The recorded fields: `(name, offset, width, doc)` per column group.
#[pyfunction]
fn fields() -> Vec<(&'static str, usize, usize, &'static str)> {
    FIELDS
        .iter()
        .map(|f| (f.name, f.offset, f.width, f.doc))
        .collect()
}

/// The preset scenario names.
#[pyfunction]
fn presets() -> Vec<&'static str> {
    bn_sim::scenario::PRESETS.to_vec()
}

/// The named methods of the registry (any `ESTIMATOR+CONTROLLER` pair is
/// accepted too).
#[pyfunction]
fn methods() -> Vec<String> {
    Registry::builtin().method_names()
}

/// Every method, estimator and controller with one line each, from the
/// registry.
#[pyfunction]
fn describe_methods() -> String {
    Registry::builtin().describe()
}

/// `(name, needs_weights)` of method `name` (a named method or
/// `ESTIMATOR+CONTROLLER`); `ValueError` naming the known ones otherwise.
#[pyfunction]
fn method_info(name: &str) -> PyResult<(String, bool)> {
    let m = Registry::builtin().method(name).map_err(value_error)?;
    Ok((m.name().into_owned(), m.needs_lstm()))
}

/// The encoding (window length, frame, normalisation, gains) stored in a
/// weights file, as a JSON object.
#[pyfunction]
fn weights_config(py: Python<'_>, path: &str) -> PyResult<String> {
    let model = py.detach(|| load_weights(path)).map_err(value_error)?;
    Ok(encoding_json(&model.config).to_string())
}

fn encoding_json(c: &ModelConfig) -> serde_json::Value {
    serde_json::json!({
        "hidden_size": c.hidden_size,
        "horizon": c.horizon,
        "frame": c.frame.name(),
        "input_offset": c.normalization.input_offset,
        "input_scale": c.normalization.input_scale,
        "output_offset": c.normalization.output_offset,
        "output_scale": c.normalization.output_scale,
        "k_t": c.k_t, "k_r": c.k_r, "d_star": c.d_star, "dt": c.dt,
    })
}

/// Cut training windows: `(X [N, l, 4], Y [N, 4], trial position [N], step [N])`.
type Cut<'py> = (
    Bound<'py, PyArray3<f32>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
);

/// Cuts LSTM training windows from recorded arrays, encoded as the model
/// sees them (frame and normalisation), exactly as `bn-cli train` collects
/// them.
///
/// `observation` is `[T, S, 4]`; `agent_position`, `relative_position` and
/// `target_velocity` are `[T, S, 2]`. The encoding comes from `weights` if
/// given, else from `horizon`, `frame` (`latest-bearing` or `world`),
/// `normalization` (`gains` or `identity`), `k_t` and `d_star`.
#[pyfunction]
#[pyo3(signature = (observation, agent_position, relative_position, target_velocity, horizon, first_step, stride, frame, normalization, k_t, d_star, weights=None))]
#[allow(clippy::too_many_arguments)] // mirrors the Python keyword arguments
fn windows<'py>(
    py: Python<'py>,
    observation: PyReadonlyArray3<'py, f32>,
    agent_position: PyReadonlyArray3<'py, f32>,
    relative_position: PyReadonlyArray3<'py, f32>,
    target_velocity: PyReadonlyArray3<'py, f32>,
    horizon: usize,
    first_step: usize,
    stride: usize,
    frame: &str,
    normalization: &str,
    k_t: f32,
    d_star: f32,
    weights: Option<String>,
) -> PyResult<Cut<'py>> {
    let shape = observation.shape().to_vec();
    let [trials, steps, 4] = shape[..] else {
        return Err(PyValueError::new_err(format!(
            "observation must be [trials, steps, 4], got {shape:?}"
        )));
    };
    for (name, a) in [
        ("agent_position", &agent_position),
        ("relative_position", &relative_position),
        ("target_velocity", &target_velocity),
    ] {
        if a.shape() != [trials, steps, 2] {
            return Err(PyValueError::new_err(format!(
                "{name} must be [{trials}, {steps}, 2] like observation, got {:?}",
                a.shape()
            )));
        }
    }
    let columns = [
        (observation.as_array(), record::OBSERVATION),
        (agent_position.as_array(), record::AGENT_POSITION),
        (relative_position.as_array(), record::RELATIVE_POSITION),
        (target_velocity.as_array(), record::TARGET_VELOCITY),
    ];
    let mut rows = vec![0.0f32; trials * steps * ROW_WIDTH];
    for (array, offset) in &columns {
        for ((t, k, c), v) in array.indexed_iter() {
            rows[(t * steps + k) * ROW_WIDTH + offset + c] = *v;
        }
    }
    let recording = Recording {
        indices: (0..trials).collect(),
        steps,
        rows,
        summaries: Vec::new(),
    };
    let cut = py
        .detach(|| -> Result<_, String> {
            let from_file = weights.is_some();
            let encoding = match &weights {
                Some(path) => load_weights(path).map_err(|e| e.to_string())?.config,
                None => {
                    let frame = Frame::from_name(frame).ok_or_else(|| {
                        format!("frame `{frame}` is not `latest-bearing` or `world`")
                    })?;
                    let normalization = match normalization {
                        "gains" => Normalization::for_gains(k_t, d_star),
                        "identity" => Normalization::IDENTITY,
                        other => {
                            return Err(format!(
                                "normalization `{other}` is not `gains` or `identity`"
                            ));
                        }
                    };
                    ModelConfig {
                        hidden_size: 1,
                        horizon,
                        frame,
                        normalization,
                        k_t,
                        k_r: 1.0,
                        d_star,
                        dt: 0.02,
                    }
                }
            };
            // Too short a trial has no window at all: say so rather than
            // return empty arrays.
            let horizon = encoding.horizon;
            if horizon > steps {
                let whose = if from_file {
                    " (the weights file's)"
                } else {
                    ""
                };
                return Err(format!(
                    "horizon = {horizon}{whose} is longer than the trials, which have \
                     {steps} steps: a window needs {horizon} steps, so there is none; \
                     use horizon <= {steps} or generate trials of at least {horizon} steps"
                ));
            }
            if first_step >= steps {
                return Err(format!(
                    "first_step = {first_step} is not below the number of steps ({steps}): \
                     there is no window; use first_step < {steps}"
                ));
            }
            recording
                .windows(&encoding, first_step, stride)
                .map_err(|e| e.to_string())
        })
        .map_err(PyValueError::new_err)?;
    let n = cut.len();
    let l = cut.horizon;
    let x: Vec<f32> = cut.inputs.iter().flatten().copied().collect();
    let y: Vec<f32> = cut.targets.iter().flatten().copied().collect();
    Ok((
        PyArray1::from_vec(py, x).reshape([n, l, 4])?,
        PyArray1::from_vec(py, y).reshape([n, 4])?,
        PyArray1::from_vec(py, cut.trial.iter().map(|&t| i64::from(t)).collect()),
        PyArray1::from_vec(py, cut.step.iter().map(|&k| i64::from(k)).collect()),
    ))
}

/// The raw network forward of a weights file (no frame, no normalisation):
/// `inputs [N, l, 4]` → `[N, 4]`, as the Rust loader computes it.
#[pyfunction]
fn lstm_forward<'py>(
    py: Python<'py>,
    weights: &str,
    inputs: PyReadonlyArray3<'py, f32>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let shape = inputs.shape().to_vec();
    let [n, l, 4] = shape[..] else {
        return Err(PyValueError::new_err(format!(
            "inputs must be [N, l, 4], got {shape:?}"
        )));
    };
    // The Python wrapper passes a C-contiguous array.
    let flat: Vec<[f32; 4]> = inputs
        .as_slice()
        .map_err(|_| PyValueError::new_err("inputs must be C-contiguous"))?
        .chunks_exact(4)
        .map(|s| [s[0], s[1], s[2], s[3]])
        .collect();
    let out = py
        .detach(|| -> Result<Vec<f32>, SimError> {
            let model = load_weights(weights)?;
            let mut scratch = vec![0.0f32; model.model.scratch_len()];
            let mut out = Vec::with_capacity(n * 4);
            for w in flat.chunks(l.max(1)) {
                let y = model.model.forward(w, &mut scratch)?;
                out.extend_from_slice(&y);
            }
            Ok(out)
        })
        .map_err(value_error)?;
    PyArray1::from_vec(py, out).reshape([n, 4])
}

/// Replay arrays: estimates `[N, T, 4]`, covariances `[N, T, 4, 4]` and
/// failed-step flags `[N, T]`.
type ReplayArrays<'py> = (
    Bound<'py, PyArray3<f32>>,
    Bound<'py, PyAny>,
    Bound<'py, PyArray2<bool>>,
);

/// Runs `estimator` open loop on recorded observations: `bearing`,
/// `agent_velocity` and `agent_position` are float32 `[N, T, 2]` (C order),
/// the scenario gives the time step, the prior and the estimator's table.
#[pyfunction]
#[pyo3(signature = (scenario, estimator, bearing, agent_velocity, agent_position, weights=None, threads=0))]
#[allow(clippy::too_many_arguments, reason = "mirrors the Python keyword API")]
fn replay<'py>(
    py: Python<'py>,
    scenario: &str,
    estimator: &str,
    bearing: PyReadonlyArray3<'py, f32>,
    agent_velocity: PyReadonlyArray3<'py, f32>,
    agent_position: PyReadonlyArray3<'py, f32>,
    weights: Option<String>,
    threads: usize,
) -> PyResult<ReplayArrays<'py>> {
    let scenario: Scenario = serde_json::from_str(scenario).map_err(value_error)?;
    let shape = bearing.shape().to_vec();
    let [n, t, 2] = shape[..] else {
        return Err(PyValueError::new_err(format!(
            "bearing must be [N, T, 2], got {shape:?}"
        )));
    };
    for (name, a) in [
        ("agent_velocity", &agent_velocity),
        ("agent_position", &agent_position),
    ] {
        if a.shape() != [n, t, 2] {
            return Err(PyValueError::new_err(format!(
                "{name} must have the shape of bearing {:?}, got {:?}",
                [n, t, 2],
                a.shape()
            )));
        }
    }
    let pairs = |a: &PyReadonlyArray3<'py, f32>, name: &str| -> PyResult<Vec<[f32; 2]>> {
        Ok(a.as_slice()
            .map_err(|_| PyValueError::new_err(format!("{name} must be C-contiguous")))?
            .chunks_exact(2)
            .map(|c| [c[0], c[1]])
            .collect())
    };
    let (b, v, p) = (
        pairs(&bearing, "bearing")?,
        pairs(&agent_velocity, "agent_velocity")?,
        pairs(&agent_position, "agent_position")?,
    );
    let estimator = estimator.to_string();
    let out = py.detach(|| -> PyResult<Vec<bn_sim::replay::Replayed>> {
        let models = models_for(weights.as_deref(), &scenario)?;
        let trials: Vec<bn_sim::replay::Recorded> = (0..n)
            .map(|i| bn_sim::replay::Recorded {
                bearing: b[i * t..(i + 1) * t].to_vec(),
                agent_velocity: v[i * t..(i + 1) * t].to_vec(),
                agent_position: p[i * t..(i + 1) * t].to_vec(),
            })
            .collect();
        on_pool(threads, || {
            bn_sim::replay::replay(&scenario, &models, &estimator, &trials).map_err(value_error)
        })?
    })?;
    let mut est: Vec<f32> = Vec::with_capacity(n * t * 4);
    let mut cov: Vec<f32> = Vec::with_capacity(n * t * 16);
    let mut failed: Vec<bool> = Vec::with_capacity(n * t);
    for r in &out {
        est.extend(r.estimates.iter().flatten());
        cov.extend(r.covariances.iter().flatten());
        failed.extend_from_slice(&r.failed);
    }
    Ok((
        PyArray1::from_vec(py, est).reshape([n, t, 4])?,
        PyArray1::from_vec(py, cov)
            .reshape([n, t, 4, 4])?
            .into_any(),
        PyArray1::from_vec(py, failed).reshape([n, t])?,
    ))
}

/// Records trial `index` of the scenario once per method (comma-separated
/// `methods`) as an MCAP file for Foxglove at `path`; returns the message
/// count per topic.
#[pyfunction]
#[pyo3(signature = (scenario, methods, index, path, weights=None))]
fn record_mcap(
    py: Python<'_>,
    scenario: &str,
    methods: &str,
    index: usize,
    path: &str,
    weights: Option<String>,
) -> PyResult<alloc::collections::BTreeMap<String, u64>> {
    let scenario: Scenario = serde_json::from_str(scenario).map_err(value_error)?;
    let methods = Method::parse_list(methods).map_err(value_error)?;
    py.detach(|| -> PyResult<_> {
        let models = models_for(weights.as_deref(), &scenario)?;
        let runs = bn_sim::mcap_log::record_methods(&scenario, &methods, &models, index)
            .map_err(value_error)?;
        let mut buffer = std::io::Cursor::new(Vec::new());
        let stats =
            bn_sim::mcap_log::write_mcap(&mut buffer, &runs, scenario.control.d_star, scenario.dt)
                .map_err(value_error)?;
        std::fs::write(path, buffer.into_inner())
            .map_err(|e| PyValueError::new_err(format!("cannot write `{path}`: {e}")))?;
        Ok(stats.messages)
    })
}

/// The native half of the `bn_sim` package.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(resolve_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(generate, m)?)?;
    m.add_function(wrap_pyfunction!(summarize, m)?)?;
    m.add_function(wrap_pyfunction!(record_mcap, m)?)?;
    m.add_function(wrap_pyfunction!(replay, m)?)?;
    m.add_function(wrap_pyfunction!(fields, m)?)?;
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    m.add_function(wrap_pyfunction!(methods, m)?)?;
    m.add_function(wrap_pyfunction!(describe_methods, m)?)?;
    m.add_function(wrap_pyfunction!(method_info, m)?)?;
    m.add_function(wrap_pyfunction!(weights_config, m)?)?;
    m.add_function(wrap_pyfunction!(windows, m)?)?;
    m.add_function(wrap_pyfunction!(lstm_forward, m)?)?;
    m.add("ROW_WIDTH", ROW_WIDTH)?;
    // The crate's version, which is also the wheel's (maturin reads it).
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
